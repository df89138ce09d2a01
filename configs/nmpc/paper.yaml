# The paper's NMPC (Papadimitriou et al., ECC 2021; docs/model.md, section 9), as faithful as the
# paper allows.
# Physical constants (gravity, drag, time constants, arm geometry, actuator limits) are NOT here:
# they come from the env's EnvConfig (configs/env/default.yaml). Load with
# `NMPCPolicy.from_config("configs/nmpc/paper.yaml", env)`; keyword overrides win over this file.
formulation: paper           # paper: centre-in-opening and width products of [h]_+ (penalty form)
solver: fatrop               # fatrop | ipopt | panoc (alpaqa, the paper's method) | rti; docs/nmpc.md
horizon: 40                  # N
ts: 0.05                     # s, sampling time of the prediction model (RK4, as the env)

weights:
  # order as in the paper's text, named so nobody has to remember it
  state: [5, 5, 9, 9, 9, 9, 1, 1]      # Qx on [px, py, pz, vx, vy, vz, phi, theta]
  input: {roll: 5, pitch: 5, thrust: 10, arms: 9}        # Qu, u_r = [g, 0, 0, pi/4 x4]
  rate: {roll: 20, pitch: 20, thrust: 20, arms: 10}      # Qdu on u_j - u_{j-1}
  centre: [0, 10, 10]                                    # Qc on p - p_obs
  centre_radius: 1.0         # m: Qc is on while the vehicle is this close to the entrance centre

paper:
  d_safe: 0.3                # m: the width constraint acts inside this ball around the centre
  tighten: 0.0               # m: shrink the hole radius / half sizes and the width limit [choice]
  normalise: true            # scale every [h]_+ factor to ~1 inside the wall (the raw products
                             #    are ~1e-5, too small for a penalty solver) [choice]
  penalty: 2000.0            # weight of the squared products in the penalty form
  fold_distance: 1.5         # m: within this distance of a passable opening u_r's arms fold to fit
                             #    it. 0 = the paper's literal u_r (always X), which parks in front
                             #    of the wall (a local minimum, docs/nmpc.md): [choice]
  fold_margin: 0.02
  multistart: false          # the paper has no second start (set true to add the through-guess)

exact:
  margin: 0.003
  margin_room: 0.3
  margin_max: 0.03
  slab_margin: 0.1
  funnel_gain: 100.0
  fold_distance: 1.5
  fold_margin: 0.06
  unfold_gap: 0.1
  hold_impassable: true
  hold_gap: 0.1
  multistart: false
  guess_speed: 1.0

solver_options:
  ipopt: {max_iter: 100, tol: 1.0e-4, acceptable_tol: 1.0e-2}
  fatrop: {max_iter: 100, tol: 1.0e-4, mu_init: 1.0e-3}   # mu_init: 27 -> 19 iterations a step
  panoc: {tolerance: 1.0e-3, max_iter: 2000, alm_max_iter: 20, initial_penalty: 1.0e4,
          lbfgs_memory: 20, symbolic: sx}   # sx: unrolled (slow compile, fast run) | mx
  # rti: one QP per step (sqp_iter), up to cold_iter on a cold start; HPIPM mode/tol/iter_max;
  # geometry rows with more than `screen` m of room at the linearisation point are left out;
  # soft/soft2: linear/quadratic weights of the geometry rows' slacks (0 = hard constraints)
  rti: {sqp_iter: 1, cold_iter: 3, step_tol: 1.0e-4, mode: speed_abs, tol: 1.0e-3, iter_max: 50,
        mu0: 100.0, screen: 0.5, regularization: 1.0e-6, soft: 100.0, soft2: 100.0}

timeout: 1.0                 # s per solve; a slower or failed solve falls back to the shifted plan
warm_start: true             # from the previous plan, shifted one step
warm_start_duals: true       # also its multipliers (IPOPT: shifted per stage; PANOC: as they are)
accept_feasible: true        # a non-converged multiple-shooting iterate that satisfies every
feasibility_tol: 1.0e-6      #   constraint to this tolerance is used (safe, if not optimal)
codegen: true                # compile the problem's functions to C (cached on disk by content)

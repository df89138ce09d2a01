# The default expert: the paper's NMPC with the exact geometry constraint (docs/model.md, section 9).
# This file sets every NMPC key, solver options included (the code has no defaults of its own);
# other files state only their differences (`extends: exact.yaml`, e.g. paper.yaml).
# Physical constants (gravity, drag, time constants, arm geometry, actuator limits) are NOT here:
# they come from the env's EnvConfig (configs/env/default.yaml). Load with
# `NMPCPolicy(env)` or `load_nmpc_config()`; keyword overrides win over this file.
formulation: exact           # exact: every body corner and arm tip inside the opening while in the slab
solver: rti                  # rti (SQP real-time iteration, HPIPM) | fatrop | ipopt | panoc (alpaqa);
                             #   rti is the fastest correct one (docs/nmpc.md)
horizon: 40                  # N
ts: 0.05                     # s, sampling time of the prediction model (RK4, as the env)

weights:
  # order as in the paper's text, named so nobody has to remember it
  state: [5, 5, 9, 9, 9, 9, 1, 1]      # Qx on [px, py, pz, vx, vy, vz, phi, theta]
  input: {roll: 5, pitch: 5, thrust: 10, arms: 9}        # Qu, u_r = [g, 0, 0, pi/4 x4]
  rate: {roll: 20, pitch: 20, thrust: 20, arms: 10}      # Qdu on u_j - u_{j-1}
  centre: [0, 10, 10]                                    # Qc on p - p_obs
  centre_radius: 1.5         # m: Qc is on while the vehicle is this close to the entrance centre

paper:               # settings of the paper formulation (unused here)
  d_safe: 0.3                # m: the width constraint acts inside this ball around the centre
  tighten: 0.0               # m: shrink the hole radius / half sizes and the width limit [choice]
  normalise: true            # scale every [h]_+ factor to ~1 inside the wall (the raw products
                             #    are ~1e-5, too small for a penalty solver) [choice]
  penalty: 2000.0            # weight of the squared products in the penalty form
  fold_distance: 0.0         # m: >0 folds u_r's arms within this distance of a passable opening
                             #    (remedy for parking; 0 = the paper's u_r, always X)
  fold_horizon: false        # true folds u_r's arms while the previous plan reaches the d_safe
                             #    ball (+ fold_reach) of a passable opening (remedy for parking)
  fold_reach: 0.01           # m
  fold_margin: 0.02          # m: the folded u_r leaves this much room on each side
  multistart: false

exact:
  margin: 0.001              # m: points stay this far inside the rim (plus the propeller radius)
  margin_room: 0.3           # and this share of the opening's spare room (how much larger than
  margin_max: 0.03           #   the H cross-section it is), at most margin_max m, on top
  slab_margin: 0.1           # m: the constraint acts this far in front of/behind the wall, >= the
                             #    distance a point moves in one sample, so no sample pair skips it
  funnel_gain: 100.0         # 1/m: outside that band the allowed opening grows by gain * d^2
  fold_distance: 1.5         # m: within this distance of a narrower opening the arm reference
                             #    u_r moves from X to the fold that fits it (paper: always X)
  fold_margin: 0.06          # m: that fold leaves this much room on each side (an opening the X
                             #    just fits is crossed folded, not with the arm tips at the rim)
  unfold_gap: 0.1            # m: the fold is kept until the rear arm tips are this far behind
                             #    the wall (paper: until the centre is past it)
  hold_impassable: true      # an opening narrower than the H cross-section: the reference becomes
  hold_gap: 0.1              #    a hold point this far outside the constraint band, in front of it
  multistart: false          # also try a folded, centred guess through a passable opening when
                             #    the plan stops in front of it (the parking local minimum)
  guess_speed: 1.0           # m/s along that guess
  axis_approach: true        # within centre_radius of a passable opening still ahead, the
                             #   reference's y and z are the opening's (not the goal's: their pull
                             #   against the centre term makes a hover in front a local minimum)
  # Under the env's declared observation noise (noise.observation_std = s; nothing changes at
  # s = 0): the margins grow by noise_margin * s on every axis of the opening (at most noise_room
  # of the room on that axis), and the expert acts on a filtered observation
  # (morph_gym.nmpc.estimator: its own last command, the entrance's constants averaged, offsets
  # and the vehicle state predicted by the model and corrected by these shares of the
  # innovation; a jump over `jump` m is a new goal or entrance).
  noise_margin: 2.0
  noise_room: 0.3
  filter: {gain_position: 0.2, gain_velocity: 0.5, gain_attitude: 0.5, gain_arms: 0.5, jump: 0.3}
  prefer_x_ratio: 1.1        # walls (envs that observe the wall): cross level along x when that
  prefer_level_ratio: 1.05   #   leaves this clearance ratio, else level in any searched direction
                             #   when that leaves this one, else the best configuration found
  wall_corners: 4            # walls: each half-plane constrains the body's 4 corners nearest it
  approach_gap: 0.3          # walls: the reference is on the crossing line this far before the
  align_tol: 0.12            #   constraint band until the vehicle is this close to the line
  wall_iter_budget: 8        # walls: solver rti's iter_budget (its QPs near a wall are larger)

solver_options:              # one section per backend; each key is read by that backend
  ipopt: {max_iter: 100, tol: 1.0e-4, acceptable_tol: 1.0e-2, acceptable_iter: 3, mu_init: 1.0e-2,
          mu_strategy: adaptive, linear_solver: mumps,
          warm_start_bound_push: 1.0e-6, warm_start_mult_bound_push: 1.0e-6}
  fatrop: {max_iter: 100, tol: 1.0e-4, mu_init: 1.0e-3}   # mu_init: 27 -> 19 iterations a step
  panoc: {tolerance: 1.0e-3, dual_tolerance: 1.0e-3, max_iter: 2000, alm_max_iter: 20,
          initial_penalty: 1.0e+4, penalty_update_factor: 10.0, lbfgs_memory: 20,
          symbolic: sx}              # sx: unrolled (slow compile, fast run) | mx
  # rti: one QP per step (sqp_iter), up to cold_iter on a cold start, stopping once a step is
  # below step_tol or moves the first input (the one applied) by less than u0_tol of each input's
  # half range, and running another QP only while the HPIPM iterations so far plus as many as the
  # last QP took stay within iter_budget (the step's time bound, counted rather than timed so that
  # a rerun is identical: 0.3-0.5 ms an iteration, docs/nmpc.md); HPIPM mode/tol/iter_max/mu0,
  # qp_warm_start (0 off, 1 primal, 2 primal-dual);
  # geometry rows with more than `screen` m of room at the linearisation point are left out;
  # regularization is added to the QP Hessian's diagonal;
  # soft/soft2: linear/quadratic weights of the geometry rows' slacks (0 = hard constraints)
  rti: {sqp_iter: 1, cold_iter: 3, step_tol: 1.0e-4, u0_tol: 0.02, iter_budget: 20,
        mode: speed_abs, tol: 1.0e-3, iter_max: 50, mu0: 100.0, qp_warm_start: 0, screen: 0.5,
        regularization: 1.0e-6, soft: 100.0, soft2: 100.0}

timeout: 1.0                 # s per solve; a slower or failed solve falls back to the shifted plan
warm_start: true             # from the previous plan, shifted one step
warm_start_duals: true       # also its multipliers (IPOPT: shifted per stage; PANOC: as they are)
accept_feasible: true        # a non-converged multiple-shooting iterate that satisfies every
feasibility_tol: 1.0e-6      #   constraint to this tolerance is used (safe, if not optimal)
new_episode_on_command: true # an observed last command other than the one sent starts a new
                             #   episode (plan and warm start dropped); false for a labeller whose
                             #   states another policy flies (DART, DAgger): it keeps its warm
                             #   start (a velocity jump still starts a new episode)
latency_steps: 0             # control steps between an action and the vehicle acting on it: the
                             #   expert plans from its state predicted that far ahead under the
                             #   commands still in flight (rigid_body.yaml: the rigid body's 1)
thrust_adaptation: 0.0       # gain of the thrust-efficiency estimate (0: off): each step the
                             #   vertical velocity's prediction error corrects the estimated ratio
                             #   of the vehicle's acceleration to the thrust command, and the
                             #   commands sent are divided by it (rigid_body.yaml)
codegen: true                # compile the problem's functions to C (cached on disk by content)

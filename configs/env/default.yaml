# The default configuration of MorphEntrance-v0: every physical constant, actuator limit, reward
# weight and randomisation range lives here (and nowhere in code). The NMPC expert builds its CasADi
# model from the same `vehicle` and `limits` sections. Paper values: Papadimitriou et al., ECC 2021;
# the model and every [choice] the paper leaves open: docs/model.md.
#
# Load it (or a copy with overrides) with `morph_gym.load_config(path, **overrides)`.

vehicle:
  gravity: 9.81                 # m/s^2
  drag: [0.1, 0.1, 0.2]         # Ax, Ay, Az (1/s), linear drag on world-frame velocity
  tau_roll: 0.5                 # s, first-order attitude lag
  tau_pitch: 0.5
  gain_roll: 1.0                # K_phi
  gain_pitch: 1.0               # K_theta
  body_length: 0.25             # m, along the direction of travel (drawing y, world x): 2 l
  body_width: 0.25              # m, lateral (drawing x, world y): 2 w
  body_height: 0.15             # m
  arm_length: 0.30              # m, servo axis (body corner) to arm tip
  prop_radius: 0.0              # m, arms are checked as capsules of this radius (0: segments)

limits:
  thrust: [0.0, 19.62]          # mass-normalised thrust T (m/s^2); [0, 2 g] [choice]
  roll_max: 0.21                # |phi_d| (rad)
  pitch_max: 0.21               # |theta_d| (rad)
  roll_step: 0.1                # max change of phi_d per control step (rad)
  pitch_step: 0.1               # max change of theta_d per control step (rad)
  arm_range: [0.0, 1.5707963267948966]   # servo angle range (rad): 0 .. pi/2
  servo_rate: 5.0               # rad/s, servo slew rate [choice]

sim:
  dt: 0.05                      # s, control period (one RK4 step)
  episode_seconds: 10.0         # time limit (s): every env truncates at episode_seconds / dt steps
  goal_tolerance: 0.2           # m, the final goal counts as reached within this distance
  flight_box_low: [-2.0, -4.0, 0.0]
  flight_box_high: [16.0, 4.0, 5.0]
  stop_speed: 0.3               # m/s, a "held" vehicle in front of an impassable wall is slower than this
  hold_distance: 0.7            # m, target point this far in front of an impassable wall's face
  hold_range: 1.5               # m, a "held" vehicle's centre is at most this far in front of that face
  collision_tolerance: 0.0001   # m; the continuous collision check misses no contact deeper than half
                                # of this (at most 0.00025: half the thinnest wall allowed, 0.5 mm)
  terminate_on_collision: true  # false: fly on through wall contacts (info["cost"] = 1 on each),
                                # entrances and the goal still count, success needs no contact;
                                # ground contact and leaving the flight box always end the episode
  goal_sequencing: entrance     # entrance: goal k is the target once k entrances are passed;
                                # goal: goal k stays the target until the vehicle is within
                                # goal_tolerance of it (the paper's sequential goals)

reward:
  progress: 10.0                # per metre of progress towards the active target
  pass_bonus: 20.0              # per entrance passed
  goal_bonus: 30.0              # on reaching the final goal
  collision: 10.0               # penalty on collision, ground contact or leaving the flight box
                                # (50 with pass 5 / goal 20 taught PPO to stop before every wall:
                                # docs/rl.md)
  morph: 0.05                   # cost per rad^2 (mean over arms) away from the X configuration
  effort: 0.01                  # cost on |action|^2 (normalised action)
  smooth: 0.05                  # cost on |action - previous action|^2 (normalised action)
  hold: 0.5                     # per step while safely held in front of an impassable wall

randomization:
  difficulty: 1.0               # curriculum knob in [0, 1]: 0 = wide openings, small offsets, no impassable
  n_entrances: [1, 1]           # inclusive range
  cylinder_share: 0.5
  impassable_share: 0.2         # at difficulty 1
  radius: [0.16, 0.45]          # passable cylinder radius (m)
  impassable_radius: [0.05, 0.14]
  rect_width: [0.28, 0.9]       # passable rectangle width along y (m)
  impassable_rect_width: [0.08, 0.24]
  rect_height: [0.3, 0.8]       # rectangle height along z (m)
  thickness: [0.05, 0.2]        # wall thickness (m)
  start_lateral: [-0.5, 0.5]    # start y (m); start x is 0
  start_height: [0.8, 1.8]      # start z (m)
  entrance_distance: [1.5, 3.0] # x distance from the start (or the previous goal) to the next wall (m)
  entrance_lateral: [-0.5, 0.5] # entrance centre y relative to the start's y (m)
  entrance_height: [0.8, 1.8]   # entrance centre z (m)
  goal_distance: [0.8, 1.5]     # goal x behind its wall (m)
  goal_lateral: [-0.5, 0.5]     # goal y relative to its entrance centre (m)
  goal_vertical: [-0.3, 0.3]    # goal z relative to its entrance centre (m)
  clearance_ratio: [0.0, 0.0]   # [lo, hi] > 1: passable openings sized by their clearance ratio
                                # (room over what the H configuration needs) instead of radius /
                                # rect_width; [0, 0]: off
  start_speed: [0.0, 0.0]       # m/s along +x at the start (drawn only when the upper bound > 0)

noise:
  observation_std: 0.0          # Gaussian noise (in observation units) added to every observation entry
  tau_spread: 0.0               # attitude time constants drawn in tau * [1 - s, 1 + s] at each reset
  servo_rate_spread: 0.0        # servo slew rate drawn in servo_rate * [1 - s, 1 + s] at each reset
  # read only by dynamics.model: rigid_body (the paper model has no masses, rotors or latency):
  mass_spread: 0.0              # body, arm and motor masses, each drawn in m * [1 - s, 1 + s]
  inertia_spread: 0.0           # the inertia tensor (and the arms' own momentum) scaled by [1 - s, 1 + s]
  motor_constant_spread: 0.0    # the rotors' k_f and k_m scaled by one draw in [1 - s, 1 + s]
  latency_spread: 0             # latency drawn in latency_steps +- this many control steps (>= 0)

openings:                       # irregular and tilted openings (MorphEntranceIrregular-v0; off here)
  enabled: false                # true: draw the shapes below instead of cylinders and rectangles
  observe: false                # true: the observation also holds the next wall's frame and polygon
  shapes: {slot: 1.0, L: 1.0, T: 1.0, cross: 1.0, U: 1.0, polygon: 1.0}   # relative weights
  tilt_share: 0.7               # share of scenarios whose walls are turned (at difficulty 1)
  yaw: [-0.7, 0.7]              # rad, the walls' yaw (one per scenario: its walls are parallel)
  pitch: [-0.5, 0.5]            # rad, the walls' pitch (both scale with difficulty)
  roll: [-3.14159, 3.14159]     # rad, each opening's roll about the wall normal
  clearance_ratio: [1.05, 1.6]  # passable openings are scaled to a clearance ratio in this range
  impassable_ratio: [0.55, 0.9] # impassable ones to a ratio in this range
  easy_ratio: 2.2               # at difficulty 0 the passable ratios start here (not below)
  polygon_vertices: [5, 10]     # vertex count of the random (star-shaped) polygons
  max_half_size: 1.2            # m, a shape this large (half extent) is drawn as a slot instead

observation:
  mode: privileged              # privileged: the flat vector holding the next opening's exact geometry
                                # (27 entries; 67 with openings.observe); depth / tof: a Dict of an
                                # onboard sensor's frame and "state" (layout.OBS_STATE), no geometry
  privileged: false             # true (depth / tof): also the key "privileged", the privileged vector,
                                # for teachers and asymmetric critics

sensors:                        # onboard sensors, ray-cast exactly against every wall and the ground
  depth:                        # pinhole depth camera fixed to the body (docs/sensors.md)
    width: 64                   # pixels
    height: 48
    hfov_deg: 87.0              # horizontal field of view (a RealSense D435's depth FOV is 87 x 58 deg)
    position: [0.13, 0.0, 0.0]  # m, body frame (x forward, y left, z up): the front of the body
    min_range: 0.2              # m; depth (along the optical axis) outside [min, max] reads 0.0
    max_range: 10.0
    rate_hz: 30.0               # frames per second; at or above the control rate every step is a frame
    latency_steps: 0            # the observation holds the frame captured this many steps ago
    noise:
      enabled: false
      std_coeff: 0.01           # 1/m: depth error std = std_coeff z^2 (stereo; 2 % at 2 m, a D435's
                                # stated bound)
      edge_threshold: 0.05      # a relative depth jump above this to a 4-neighbour is a discontinuity
      edge_dropout: 0.5         # probability that a pixel at a discontinuity is invalid
      dropout: 0.01             # probability that any pixel is invalid
      quantization: 0.001       # m (depth units of 1 mm)
  tof:                          # multi-zone time-of-flight sensor, like a VL53L5CX (8 x 8 zones)
    zones: 8                    # zones per side
    fov_deg: 45.0               # square field of view
    rays_per_zone: 4            # each zone is the nearest return of rays_per_zone^2 rays
    position: [0.13, 0.0, 0.0]  # m, body frame
    min_range: 0.02             # m; range (along each ray) outside [min, max] reads 0.0
    max_range: 4.0
    rate_hz: 15.0               # the VL53L5CX's 8 x 8 rate
    latency_steps: 0
    noise:
      enabled: false
      range_std: 0.02           # range error std as a fraction of the range
      dropout: 0.01             # probability that a zone is invalid
      quantization: 0.001       # m

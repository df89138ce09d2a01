# Task tier "tight" (MorphEntranceTight-v0): two entrances 1.0-1.5 m apart whose passable openings
# leave little room (clearance ratio 1.03-1.35: the opening is 3-35 % larger than what the H
# configuration needs), large lateral offsets, and starts already moving (up to 0.5 m/s along x).
# Not faster: from 1 m/s the vehicle needs 0.56 m to stop (full pitch, the attitude lag), more than
# the room a wall 1.0 m ahead leaves in front of its arms (0.48-0.55 m, with the wall's
# thickness), so such a start facing an opening far off its axis cannot avoid the wall (a
# converged IPOPT solve hits it too); from 0.5 m/s it needs 0.19 m.
extends: default.yaml

sim:
  episode_seconds: 15.0
randomization:
  n_entrances: [2, 2]
  clearance_ratio: [1.03, 1.35]
  entrance_distance: [1.0, 1.5]
  entrance_lateral: [-1.0, 1.0]
  goal_distance: [0.6, 1.0]
  start_speed: [0.0, 0.5]

# Task tier "irregular" (MorphEntranceIrregular-v0): slots, L, T, cross and U shapes and random
# star-shaped polygons, convex or not, in walls turned by up to 40 degrees of yaw and 29 of pitch
# (70 % of the scenarios), each opening rolled, one to three parallel walls, about 20 % of the
# openings impassable (clearance ratio 0.55-0.9), the passable ones scaled to a clearance ratio of
# 1.05-1.6 flying level; the observation holds the next wall's frame and polygon; 30 s to fly.
extends: default.yaml

sim:
  episode_seconds: 30.0
randomization:
  n_entrances: [1, 3]
  entrance_distance: [1.5, 2.5]
  goal_distance: [0.8, 1.2]
openings:
  enabled: true
  observe: true

# Task tier "sequence" (MorphEntranceSequence-v0): two or three entrances per episode, each drawn
# as in the standard tier; 20 s to fly them all.
extends: default.yaml

sim:
  episode_seconds: 20.0
randomization:
  n_entrances: [2, 3]

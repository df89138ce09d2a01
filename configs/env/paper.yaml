# The paper's scenarios (MorphEntrancePaper-v0): the default configuration with the paper's
# 10.5 s horizon and its sequential goals. Only the differences from the base are stated.
extends: default.yaml

sim:
  episode_seconds: 10.5
  goal_sequencing: goal         # goal 1 stays the reference until the vehicle reaches it
                                # (within goal_tolerance), then goal 2

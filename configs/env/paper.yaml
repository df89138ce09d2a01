# The paper's scenarios (MorphEntrancePaper-v0): the default configuration with the paper's
# 10.5 s horizon. Only the differences from the base are stated.
extends: default.yaml

sim:
  episode_seconds: 10.5

# MorphEntranceDepth-v0: the standard task observed through the onboard depth camera (64 x 48,
# sensors.depth in default.yaml) beside the proprioceptive state; no key holds the opening's
# geometry. Every other tier takes the same mode by the override {"observation": {"mode": "depth"}}.
extends: default.yaml

observation:
  mode: depth

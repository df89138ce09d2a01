# The expert for the rigid-body vehicle (dynamics.model: rigid_body; docs/model.md, the
# rigid-body model): exact.yaml, planning from the state predicted latency_steps control steps
# ahead under the commands in flight. 3 (150 ms) was the best of 0..3 on the validation seeds of
# the standard, tight and noisy tiers (docs/model_gap.md): the vehicle's actuation latency is one
# step; its attitude loop lags the paper model's first-order lag by about as much again, and its
# servos settle later than the paper model's.
# `morph-gym evaluate --policy nmpc --model configs/nmpc/rigid_body.yaml --overrides
# '{"dynamics": {"model": "rigid_body"}}'`
extends: exact.yaml
latency_steps: 3

# The expert for the rigid-body vehicle (dynamics.model: rigid_body; docs/model.md, the
# rigid-body model): exact.yaml, planning from the state predicted latency_steps control steps
# ahead under the commands in flight, with its thrust commands divided by the thrust efficiency
# it estimates (thrust_adaptation: the noisy tier draws the vehicle's masses and motor constant,
# which the onboard controller does not know). latency_steps 2 with thrust_adaptation 0.2 had the
# best pooled validation score of the 11 pairs tried on the standard, tight and noisy tiers
# (docs/model_gap.md): the vehicle's actuation latency is one step, and its attitude loop lags
# the paper model's first-order lag by about as much again.
# `morph-gym evaluate --policy nmpc --model configs/nmpc/rigid_body.yaml --overrides
# '{"dynamics": {"model": "rigid_body"}}'`
extends: exact.yaml
latency_steps: 2
thrust_adaptation: 0.2

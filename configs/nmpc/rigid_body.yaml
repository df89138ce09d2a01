# The expert for the rigid-body vehicle (dynamics.model: rigid_body; docs/model.md, the
# rigid-body model): exact.yaml, planning from the state predicted one control step ahead under
# the command in flight, the vehicle's actuation latency (dynamics.rigid_body.latency_steps).
# `morph-gym evaluate --policy nmpc --model configs/nmpc/rigid_body.yaml --overrides
# '{"dynamics": {"model": "rigid_body"}}'`
extends: exact.yaml
latency_steps: 1

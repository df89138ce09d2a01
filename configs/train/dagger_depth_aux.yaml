# The depth student with an auxiliary head (docs/depth_students.md): `morph-gym train dagger
# --config configs/train/dagger_depth_aux.yaml --out runs/dagger_depth_aux --seed 0`.
# Against dagger_depth.yaml: a linear head on the frames' encoding predicts the next opening's
# passability (cross-entropy) and its clearance ratio capped at 2 (squared error), from the
# env's info of each labelled state; that loss, weighted 0.5, joins the action's while training.
# Validation, early stopping and acting read the action alone.
extends: dagger_depth.yaml
network:
  depth: {aux_weight: 0.5}

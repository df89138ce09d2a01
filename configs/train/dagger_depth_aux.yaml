# The depth student with an auxiliary head (docs/depth_students.md): `morph-gym train dagger
# --config configs/train/dagger_depth_aux.yaml --out runs/dagger_depth_aux --seed 0`.
# Against dagger_depth.yaml: a linear head on the frames' encoding predicts the next opening's
# passability (cross-entropy), its clearance ratio capped at 2 and its centre's offset
# (standardised, squared errors), from each labelled state's info and privileged vector
# (morph_gym_baselines.depth.AUX); that loss, weighted 0.5, joins the action's while training.
# Validation, early stopping and acting read the action alone. 12 iterations, the published
# student's budget.
extends: dagger_depth.yaml
network:
  depth: {aux_weight: 0.5}
dagger:
  iterations: 12                  # the published depth student's budget

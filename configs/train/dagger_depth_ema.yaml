# The depth student with averaged weights (docs/depth_students.md): `morph-gym train dagger
# --config configs/train/dagger_depth_ema.yaml --out runs/dagger_depth_ema --seed 0`.
# Against dagger_depth.yaml: validation scores, and every fit keeps, an exponential moving average
# of the weights (decay 0.999 per step: about half an epoch of the full aggregate) instead of the
# last step's weights. The published student's iterates swing from 0 to 88 % passable success on
# validation between consecutive iterations; an average of the steps is not one noisy snapshot.
# 12 iterations, the published student's budget.
extends: dagger_depth.yaml
training:
  ema_decay: 0.999
dagger:
  iterations: 12                  # the published depth student's budget

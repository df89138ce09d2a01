# The sensor-noise ablation of the depth student (docs/depth_students.md, "The sensor
# ablations"): the recipe of configs/train/dagger_depth.yaml trained on clean frames, the depth
# camera's noise off in every tier (the noisy tier's other noise stays on), at the published
# student's iteration budget (12).
# Run: `morph-gym train dagger --config configs/train/dagger_depth_clean.yaml
# --out runs/dagger_depth_clean --seed 0 --no-progress`.
# Every training seed is < 10000: the benchmark holds out 10000.. .
extends: dagger_depth.yaml
env:
  overrides:
    sensors: {depth: {noise: {enabled: false}}}
dagger:
  iterations: 12

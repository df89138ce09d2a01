# The memory ablation of the depth student (docs/depth_students.md, "Memory"): the recipe of
# configs/train/dagger_depth.yaml with no frame history (the network sees this step's frame only,
# network.depth.frame_lags: [0]), at the published student's iteration budget (12).
# Run: `morph-gym train dagger --config configs/train/dagger_depth_nomemory.yaml
# --out runs/dagger_depth_nomemory --seed 0 --no-progress`.
# Every training seed is < 10000: the benchmark holds out 10000.. .
extends: dagger_depth.yaml
network:
  depth: {frame_lags: [0]}
dagger:
  iterations: 12

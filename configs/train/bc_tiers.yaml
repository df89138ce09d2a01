# Behaviour cloning on every task tier: `morph-gym train bc --config configs/train/bc_tiers.yaml
# --out checkpoints/bc_tiers --seed 0`. The expert's DART-noised demonstrations of the standard
# tier (bc.yaml's) and 60 of each other tier (the datasets of dagger_tiers.yaml), the DAgger
# students' 3x128 network; validation: 50 episodes of each tier (9000..9049).
extends: bc.yaml
tiers: [standard, sequence, tight, noisy]
dataset:
  id: [morph/rti-dart-0-v0, morph/rti-dart-200-v0, morph/tiers-sequence-dart-4000-v0,
       morph/tiers-tight-dart-4000-v0, morph/tiers-noisy-dart-4000-v0]
  episodes: 580
network:
  hidden: [128, 128, 128]
eval:
  episodes: 50
  seed: 9000

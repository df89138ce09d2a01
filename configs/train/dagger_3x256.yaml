# DAgger on the NMPC expert with 3x256 networks and snapshot ensembles (the published DAgger
# policy is configs/train/dagger.yaml's single 3x128 network).
# `morph-gym train dagger --config configs/train/dagger_3x256.yaml`
# (morph_gym_baselines.imitation.train("dagger", cfg, out_dir, seed)). Iteration 0 is BC on the expert
# dataset (shared with bc.yaml, so it is recorded once); iterations 1.. roll out the
# beta-mixture, the expert labels every visited state, the learner is trained on the aggregate.
# Every training seed is < 10000: the benchmark holds out 10000..10499.
# This file with --seed 0 reproduces checkpoints/dagger_3net/dagger.pt; checkpoints/dagger_12net/dagger.pt
# is the ensemble of its runs with seeds 0..3 (docs/results/README.md, "Rebuilding the other
# checkpoints"). Expert: the RTI NMPC;
# dataset: `MINARI_DATASETS_PATH=data/minari morph-gym dataset --episodes 200 --seed 0 --noise 0.05
# --dataset-id morph/rti-dart-0-v0` and `--seed 200 --noise 0.1 --dataset-id morph/rti-dart-200-v0`).
extends: dagger.yaml
dataset:                      # the same expert data as bc.yaml (DART-noised rollouts)
  id: [morph/rti-dart-0-v0, morph/rti-dart-200-v0]
  episodes: 400
network:
  hidden: [256, 256, 256]
dagger:
  iterations: 8
  episodes_per_iteration: 60
  seed: 1000
  ensemble_last: 3            # the published policy averages the last 3 iterations' networks

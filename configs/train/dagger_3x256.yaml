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
expert: nmpc
env: {}
dataset:                      # the same expert data as bc.yaml (DART-noised rollouts)
  id: [morph/rti-dart-0-v0, morph/rti-dart-200-v0]
  root: data/minari
  episodes: 400
  seed: 0
  save: null
network:
  hidden: [256, 256, 256]
  activation: tanh
training:
  lr: 1.0e-3
  weight_decay: 0.0
  batch_size: 512
  epochs: 200                 # iteration 0 (BC)
  val_fraction: 0.1
  patience: 20
  threads: 1
  mirror: false               # add the mirror image (y -> -y) of every labelled state
eval:                         # validation rollouts after every iteration (success vs queries)
  episodes: 100
  seed: 9000
dagger:
  iterations: 8
  episodes_per_iteration: 60  # iteration i uses seeds seed + (i-1)*60 + k
  seed: 1000
  epochs_per_iteration: 30    # further training on the aggregate (warm start, early stopping)
  beta:                       # expert share of the executed actions in iteration i >= 1
    schedule: exponential     # exponential: start * decay**(i-1) | linear: to 0 | constant
    start: 0.5
    decay: 0.5
  fallback:                   # the expert's action is executed instead of the learner's when
    enabled: true
    max_deviation: 0.6        # |a_learner - a_expert|_inf > this (action units), or
    min_clearance: 0.03       # the last step's clearance to a wall < this (m)
  save_data: null             # a Minari id: also write the relabelled DAgger episodes
  ensemble_last: 3            # the saved policy averages the networks of the last 3 iterations

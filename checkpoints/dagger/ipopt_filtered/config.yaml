expert: nmpc
env: {}
dataset:
  path: data/il/nmpc_part_*.npz
  episodes: 100
  seed: 0
  save: null
network:
  hidden:
  - 256
  - 256
  activation: tanh
training:
  lr: 0.001
  weight_decay: 0.0
  batch_size: 256
  epochs: 300
  val_fraction: 0.1
  patience: 25
  threads: 1
  mirror: false
eval:
  episodes: 100
  seed: 9000
dagger:
  iterations: 3
  episodes_per_iteration: 10
  seed: 3000
  epochs_per_iteration: 80
  beta:
    schedule: exponential
    start: 0.5
    decay: 0.5
  fallback:
    enabled: true
    max_deviation: 0.6
    min_clearance: 0.03
  save_data: data/il/dagger_ipopt_filtered_aggregate.npz
  drop_failed_labels: true
expert_options:
  solver: ipopt

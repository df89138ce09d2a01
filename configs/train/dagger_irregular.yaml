# DAgger on the NMPC expert on MorphEntranceIrregular-v0 (turned walls, polygon openings; the
# observation holds the wall's frame and polygon: 67 entries): `morph-gym train dagger --config
# configs/train/dagger_irregular.yaml --seed 0 --out checkpoints/dagger_irregular` reproduces
# checkpoints/dagger_irregular (docs/imitation.md, "The irregular task").
# Differences from dagger.yaml, and why:
# - the env: `config: irregular` (the id MorphEntranceIrregular-v0 is the same env);
# - the initial data is a fresh recording of 250 expert episodes (no committed dataset exists for
#   this task), seeds 5000..5249;
# - the network also sees the vehicle's position, the goal offset and the velocity in the next
#   wall's frame (network.wall_features; imitation.wall_features);
# - 3 DAgger iterations of 40 episodes (seeds 6000..6119) and 2x256 networks: 6.5 minutes on this
#   machine's 2 cores (an expert action costs about 2 ms, an episode up to 600 steps);
# - 40 validation episodes per iteration (seeds 9000..9039) instead of 100, for the same reason.
# Every training seed is < 10000: the benchmark holds out 10000..10499, validation is 9000.. .
expert: nmpc
env: {config: irregular}
dataset:
  id: null
  root: null
  episodes: 250
  seed: 5000
  save: null
network:
  hidden: [256, 256]
  activation: tanh
  wall_features: true
training:
  lr: 1.0e-3
  weight_decay: 0.0
  batch_size: 512
  epochs: 150
  val_fraction: 0.1
  patience: 15
  threads: 1
  mirror: false
eval:
  episodes: 40
  seed: 9000
dagger:
  iterations: 3
  episodes_per_iteration: 40
  seed: 6000                    # iteration i uses seeds 6000 + (i-1)*40 + k
  epochs_per_iteration: 30
  beta: {schedule: exponential, start: 0.5, decay: 0.5}
  fallback: {enabled: true, max_deviation: 0.6, min_clearance: 0.03}
  save_data: null
  ensemble_last: 1

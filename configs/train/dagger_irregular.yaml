# DAgger on the NMPC expert on MorphEntranceIrregular-v0 (turned walls, polygon openings; the
# observation holds the wall's frame and polygon: 67 entries): `morph-gym train dagger --config
# configs/train/dagger_irregular.yaml --seed 0 --out checkpoints/dagger_irregular`, then
# `python -m morph_gym_baselines.imitation weights checkpoints/dagger_irregular/dagger.pt int8
# --output checkpoints/dagger_irregular/dagger.pt` (act with int8 layers: a quarter of the
# weights' bytes, the same held-out outcomes) reproduces checkpoints/dagger_irregular
# (docs/imitation.md, "The irregular task").
# Differences from dagger.yaml, and why:
# - the env: `config: irregular` (the id MorphEntranceIrregular-v0 is the same env);
# - the initial data is a fresh recording of 250 expert episodes (no committed dataset exists for
#   this task), seeds 5000..5249;
# - the network also sees the vehicle's position, the goal offset and the velocity in the next
#   wall's frame (network.wall_features) and the expert's plan for the next opening, which the
#   student computes itself with the passability search (network.plan_features:
#   morph_gym_baselines.features.PlanFeatures): where the plan aims, the crossing line and where
#   the vehicle is relative to it, the servo references, passable or not, the room;
# - the labeller keeps its warm start while the learner flies (new_episode_on_command: false: a
#   cold start per label gives labels the aggregate cannot fit);
# - the learner averages 6 networks of 2x128 (network.members; network k initialised and fitted
#   with seed + k): single networks of this task differ from seed to seed by 64-86 % passable and
#   10-16 % collisions on validation, and their mean collides about half as often as one 2x256
#   network (docs/imitation.md); 6 x 2x128 costs about twice one 2x256 network's multiply-adds;
# - 4 DAgger iterations of 60 episodes (seeds 6000..6239), 100 validation episodes per iteration
#   (seeds 9000..9099), and the iterate with the best validation score is kept (dagger.keep: best;
#   the closed-loop rates swing between iterations).
# Every training seed is < 10000: the benchmark holds out 10000..10499, validation is 9000.. .
expert: nmpc
expert_options: {new_episode_on_command: false}
env: {config: irregular}
dataset:
  id: null
  root: null
  episodes: 250
  seed: 5000
  save: null
network:
  hidden: [128, 128]
  members: 6
  activation: tanh
  wall_features: true
  plan_features: true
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
  episodes: 100
  seed: 9000
dagger:
  iterations: 4
  episodes_per_iteration: 60
  seed: 6000                    # iteration i uses seeds 6000 + (i-1)*60 + k
  epochs_per_iteration: 30
  beta: {schedule: exponential, start: 0.5, decay: 0.5}
  fallback: {enabled: true, max_deviation: 0.6, min_clearance: 0.03}
  save_data: null
  ensemble_last: 1
  keep: best

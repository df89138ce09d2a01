# The depth student of the NMPC expert (docs/depth_students.md):
# `morph-gym train dagger --config configs/train/dagger_depth.yaml --out runs/dagger_depth --seed 0`.
# The student (network.type: depth, morph_gym_baselines.depth) acts on obs["depth"] and
# obs["state"] only; the expert labels every visited state from obs["privileged"] (the env is made
# with observation.privileged: true; the student never reads that key).
# - every tier (standard, sequence, tight, noisy, irregular), the depth camera's noise on in all of
#   them (the noisy tier has it on by its config; the override turns it on in the others), so the
#   student is trained on noisy frames everywhere;
# - the initial data: 200 expert episodes cycling the five tiers (seeds 0..199, DART noise 0.03
#   on the executed action), kept in memory;
# - DAgger: episodes cycle standard, sequence, tight, tight, noisy, irregular (the tight tier twice),
#   seeds from 5000; the labeller keeps its warm start (new_episode_on_command: false);
# - the aggregate keeps each frame pooled to 24 x 32 in float16 and at most 300 000 labels;
# - the fit: every label also mirrored (training.mirror: frames flipped, state and action
#   mirrored), weight decay 1e-4, 6 epochs per iteration (without these the first run overfit by
#   episode);
# - validation: 10 episodes of each tier (seeds 9000..9009) after every iteration; the iterate of
#   the best pooled validation score is kept at the end, every iterate saved (the published
#   checkpoint: iteration 11 of a run stopped after 12, chosen on 40 validation episodes per tier).
# Run: `morph-gym train dagger --config configs/train/dagger_depth.yaml --out runs/dagger_depth
# --seed 0 --no-progress`; 12 iterations took 61 min on AMD EPYC, 2 cores.
# Every training seed is < 10000: the benchmark holds out 10000.. .
expert: nmpc
expert_options: {new_episode_on_command: false}
env:
  overrides:
    observation: {mode: depth, privileged: true}
    sensors: {depth: {noise: {enabled: true}}}
tiers: [standard, sequence, tight, noisy, irregular]
dataset:
  id: null
  episodes: 200
  seed: 0
  cycle_tiers: true
  noise: 0.03
network:
  type: depth
  hidden: [128, 128]
  activation: elu
  depth: {frame_lags: [0, 5, 10], channels: [8, 16, 16], encoding: 64, state_hidden: 64}
training:
  lr: 1.0e-3
  batch_size: 256
  epochs: 100
  val_fraction: 0.1
  patience: 10
  weight_decay: 1.0e-4
  mirror: true
  threads: 2
eval:
  episodes: 10
  seed: 9000
dagger:
  iterations: 30
  episodes_per_iteration: 90
  seed: 5000
  epochs_per_iteration: 6
  tier_weights: {tight: 2}
  max_labels: 300000
  keep: best
  save_iterates: true
  beta: {schedule: exponential, start: 0.5, decay: 0.7}
  fallback: {enabled: true, max_deviation: 0.6, min_clearance: 0.03}

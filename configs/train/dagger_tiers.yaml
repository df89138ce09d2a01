# DAgger on every task tier, ONE 3x128 network (docs/imitation.md, "Students on every tier"):
# `morph-gym train dagger --config configs/train/dagger_tiers.yaml --out checkpoints/dagger_tiers
# --seed 0`. Differences from dagger.yaml, and why:
# - tiers: the DAgger rollouts cycle through standard, sequence, tight and noisy (episode k of an
#   iteration flies tier k mod 4, labelled by that tier's expert), so that the learner visits and
#   is corrected on the states of every tier; validation: 50 episodes of each tier (9000..9049);
# - the initial data adds 60 DART-noised expert episodes of each other tier, recorded with
#   `MINARI_DATASETS_PATH=$PWD/data/minari morph-gym dataset --env-id MorphEntranceSequence-v0
#   --episodes 60 --seed 4000 --noise 0.05 --expert-options '{"new_episode_on_command": false}'
#   --data-format zip-lzma --dataset-id morph/tiers-sequence-dart-4000-v0`, likewise Noisy, and
#   Tight with --noise 0.02 (at 0.05 the noise alone crashes 70 % of the tight episodes early);
# - the labeller keeps its warm start while another policy flies (new_episode_on_command: false:
#   one QP per label instead of a cold start per label, ~3x cheaper);
# - DAgger seeds from 5000 (the tier datasets use 4000..4059); 25 iterations of 80 episodes, 30
#   epochs each, the tight tier twice in the cycle (standard, sequence, tight, tight, noisy: 32
#   tight episodes per iteration, 16 of each other tier), and the iterate with the best pooled
#   validation score is kept (validation kept improving to about iteration 22; with 10 iterations
#   and equal shares the tight tier stayed near 40 % passable: docs/imitation.md).
# Every training seed is < 10000: the benchmark holds out 10000.. .
extends: dagger.yaml
tiers: [standard, sequence, tight, noisy]
expert_options: {new_episode_on_command: false}
dataset:
  id: [morph/rti-dart-0-v0, morph/rti-dart-200-v0, morph/rti-ens12-2000-v0,
       morph/tiers-sequence-dart-4000-v0, morph/tiers-tight-dart-4000-v0,
       morph/tiers-noisy-dart-4000-v0]
  episodes: 980
eval:
  episodes: 50
  seed: 9000
dagger:
  seed: 5000
  iterations: 25
  tier_weights: {tight: 2}
  keep: best

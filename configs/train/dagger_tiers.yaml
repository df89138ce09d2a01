# DAgger on every task tier, 3x128 networks (docs/imitation.md, "Students on every tier"):
# `morph-gym train dagger --config configs/train/dagger_tiers.yaml --out runs/dagger_tiers
# --seed 0` (60 min here), then checkpoints/dagger_tiers is the mean of three of its iterates
# and the network of checkpoints/dagger_tiers_single (configs/train/dagger_tiers_single.yaml, the
# same data and normalisation): `python -m morph_gym_baselines.imitation ensemble
# runs/dagger_tiers/iterates/dagger_032.pt runs/dagger_tiers/iterates/dagger_030.pt
# runs/dagger_tiers/iterates/dagger_038.pt checkpoints/dagger_tiers_single/dagger.pt --output
# checkpoints/dagger_tiers/dagger.pt` (the iterates: the best, second and fourth best on the
# run's validation; the ensemble chosen among ensembles on validation seeds 9000..9199:
# docs/imitation.md).
# Differences from dagger.yaml, and why:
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
# - DAgger seeds from 5000 (the tier datasets use 4000..4059); 40 iterations of 80 episodes, 30
#   epochs each, the tight tier three times in the cycle (standard, sequence, tight x 3, noisy:
#   40 tight episodes per iteration, 13-14 of each other tier), the iterate with the best pooled
#   validation score kept as dagger.pt and every iterate saved (save_iterates) for the ensemble
#   (the tight tier's validation rose to about iteration 30; with 25 iterations and the tight tier
#   twice it held out 83.5 % passable: checkpoints/dagger_tiers_single, configs/train/
#   dagger_tiers_single.yaml).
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
  iterations: 40
  tier_weights: {tight: 3}
  keep: best
  save_iterates: true

# SAC with the expert's demonstrations in its replay, in the spirit of RLPD (Ball et al., ICML
# 2023): `morph-gym train sac --config configs/train/sac_prior.yaml --seeds 0 1 2 --out
# runs/sac_prior` (docs/rl.md); seed 0 is checkpoints/sac_prior.
# Against sac.yaml: the all-tier student's four tiers at once (tiers), half of every batch drawn
# from the shipped expert datasets of those tiers (prior_data, symmetric sampling; the expert is
# never queried while training: baselines/prior_replay.py), 16 gradient steps per vector step
# (update-to-data 0.25), and a budget of 2e6 env-steps.
extends: sac.yaml
tiers: [standard, sequence, tight, noisy]
total_timesteps: 2000000
prior_data:
  datasets: [data/minari/morph/rti-dart-200-v0, data/minari/morph/tiers-sequence-dart-4000-v0,
             data/minari/morph/tiers-tight-dart-4000-v0, data/minari/morph/tiers-noisy-dart-4000-v0]
  ratio: 0.5
hyperparams: {gradient_steps: 16}
eval: {freq: 250000, episodes: 125, seed: 5000, difficulty: 1.0, env: {}}

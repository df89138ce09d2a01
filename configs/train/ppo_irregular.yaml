# PPO from scratch on the irregular tier (polygon openings in turned walls; the 67-entry
# privileged vector with the wall's fields): `morph-gym train ppo --config
# configs/train/ppo_irregular.yaml --seeds 0 1 2 --out runs/ppo_irregular` (docs/rl.md).
# checkpoints/ppo_irregular is seed 0, stopped at 20M env-steps (a tenth of this budget).
# Against ppo.yaml: the irregular tier (tiers: [irregular]), validated on 500 of its episodes
# (seeds 5000..5499), and a budget of 2e8 env-steps.
extends: ppo.yaml
tiers: [irregular]
total_timesteps: 200000000
eval: {freq: 2000000, episodes: 500, seed: 5000, difficulty: 1.0, env: {}}

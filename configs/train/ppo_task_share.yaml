# PPO trained on the task's own share of impassable openings (20 % at full difficulty) instead of
# ppo.yaml's 50 %: the ablation that shows why ppo.yaml raises it (docs/rl.md).
# `morph-gym train ppo --config configs/train/ppo_task_share.yaml`
extends: ppo.yaml
env: {overrides: {randomization: {impassable_share: 0.2}}}

# Ablation: PPO with the first reward weights (collision 50, pass 5, goal 20) and a curriculum
# from difficulty 0.2 over 60 % of the run. It learned to stop safely in front of every wall
# (docs/rl.md). `morph-gym train ppo --config configs/train/ppo_penalty50.yaml`
extends: ppo.yaml
curriculum: {start: 0.2, end: 1.0, fraction: 0.6}
env:
  overrides:
    reward: {collision: 50.0, pass_bonus: 5.0, goal_bonus: 20.0}

# Ablation: PPO with the first reward weights (collision 50, pass 5, goal 20) and a curriculum
# from difficulty 0.2 over 60 % of the run. It learned to stop safely in front of every wall
# (docs/rl.md). `morph-gym train ppo --config configs/train/ppo_penalty50.yaml`
algo: ppo
torch_threads: 1             # see baselines/rl.py
n_envs: 32                    # native batched env; one compiled step for all of them
total_timesteps: 1000000
policy: MlpPolicy
policy_kwargs:
  net_arch: {pi: [256, 256], vf: [256, 256]}
  log_std_init: -0.5
hyperparams:
  n_steps: 256                # 32 x 256 = 8192 transitions per update
  batch_size: 2048
  n_epochs: 10
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, gamma: 0.99}
curriculum: {start: 0.2, end: 1.0, fraction: 0.6}   # difficulty from 0.2 to 1 over 60 % of the run
eval: {freq: 100000, episodes: 50, seed: 5000, difficulty: 1.0}
env:
  overrides:
    reward: {collision: 50.0, pass_bonus: 5.0, goal_bonus: 20.0}

# PPO on MorphEntrance-v0. `morph-gym train ppo --config configs/train/ppo.yaml`
# The same values for rl-zoo3: configs/rlzoo/ppo.yml (docs/rl.md).
# The curriculum starts from openings wider than the X configuration (difficulty 0) and reaches the
# full randomisation at 80 % of the run.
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
curriculum: {start: 0.0, end: 1.0, fraction: 0.8}
eval: {freq: 100000, episodes: 50, seed: 5000, difficulty: 1.0}
env: {}

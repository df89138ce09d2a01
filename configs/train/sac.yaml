# SAC on MorphEntrance-v0 (rl-zoo style). `morph-gym train sac --config configs/train/sac.yaml`
algo: sac
torch_threads: 1             # see baselines/rl.py
n_envs: 4                     # 4 transitions per vector step
total_timesteps: 300000      # 3e5 (30-50 min on one core of a shared 2-core machine)
policy: MlpPolicy
policy_kwargs: {net_arch: [256, 256]}
hyperparams:
  learning_rate: 0.0003
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1           # 1 update per 4 transitions (update-to-data 0.25, to fit the CPU budget)
  ent_coef: auto
normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
curriculum: {start: 0.0, end: 1.0, fraction: 0.8}
eval: {freq: 50000, episodes: 50, seed: 5000, difficulty: 1.0}
env: {}

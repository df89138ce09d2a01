algo: ppo
seed: 0
torch_threads: 1
n_envs: 1024
total_timesteps: 40000000
policy: MlpPolicy
policy_kwargs:
  net_arch:
    pi:
    - 64
    - 64
    vf:
    - 64
    - 64
  log_std_init: -0.5
hyperparams:
  n_steps: 32
  batch_size: 8192
  n_epochs: 4
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
normalize:
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
  gamma: 0.99
curriculum:
  start: 0.0
  end: 1.0
  fraction: 0.4
eval:
  freq: 2000000
  episodes: 500
  seed: 5000
  difficulty: 1.0
  env: {}
env:
  overrides:
    randomization:
      impassable_share: 0.5
tiers:
- irregular

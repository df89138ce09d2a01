algo: ppo
seed: 0
torch_threads: 1
n_envs: 1024
total_timesteps: 10000000
policy: MlpPolicy
init:
  student: checkpoints/dagger_tiers_single
  log_std_init: -3.5
  critic:
  - 128
  - 128
  critic_warmup: 1000000
  bc_coef: 1.0
  bc_until: 1.0
  bc_steps: 4
hyperparams:
  n_steps: 32
  batch_size: 8192
  n_epochs: 4
  learning_rate: 3.0e-05
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.1
  target_kl: 0.01
  ent_coef: 0.0
  max_grad_norm: 0.5
normalize:
  norm_obs: false
  norm_reward: true
  clip_obs: 10.0
  gamma: 0.99
eval:
  freq: 1000000
  episodes: 500
  seed: 8000
  difficulty: 1.0
  env: {}
env:
  overrides:
    reward:
      collision: 50.0

algo: sac
seed: 3
torch_threads: 1
n_envs: 64
total_timesteps: 3000000
policy: MlpPolicy
policy_kwargs:
  net_arch:
  - 128
  - 128
  use_sde: false
hyperparams:
  learning_rate: 0.0003
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 8
  ent_coef: auto
  n_steps: 5
normalize:
  norm_obs: true
  norm_reward: false
  clip_obs: 10.0
curriculum:
  start: 0.0
  end: 1.0
  fraction: 0.4
eval:
  freq: 250000
  episodes: 500
  seed: 5000
  difficulty: 1.0
  env: {}
env:
  overrides:
    randomization:
      impassable_share: 0.5

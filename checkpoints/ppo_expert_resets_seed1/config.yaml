algo: ppo
seed: 1
torch_threads: 1
n_envs: 32
total_timesteps: 1000000
policy: MlpPolicy
policy_kwargs:
  net_arch:
    pi:
    - 256
    - 256
    vf:
    - 256
    - 256
  log_std_init: -0.5
hyperparams:
  n_steps: 256
  batch_size: 2048
  n_epochs: 10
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
  fraction: 0.8
start_states:
  path: data/rl/expert_states_4000.npz
  probability: 0.5
eval:
  freq: 100000
  episodes: 50
  seed: 5000
  difficulty: 1.0
env: {}

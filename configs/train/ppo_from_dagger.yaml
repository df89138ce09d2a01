# PPO started from the DAgger student: `morph-gym train ppo --config
# configs/train/ppo_from_dagger.yaml --seed 0 --out checkpoints/ppo_from_dagger` (docs/rl.md).
# The actor is checkpoints/dagger's network (its fixed input standardisation as the features
# layer, the action de-standardisation folded into the last layer) with a small exploration
# noise; for the first 2M env-steps only the critic learns, and until 30 % of the run each update
# is followed by behaviour-cloning steps toward the student with a weight falling to zero.
# Against ppo.yaml: the network and the init block, no observation normalisation (the student's
# is fixed), no curriculum (the student already flies the full task), the budget.
algo: ppo
torch_threads: 1
n_envs: 1024
total_timesteps: 20000000
policy: MlpPolicy
init:
  student: checkpoints/dagger
  log_std_init: -1.6            # std 0.2 in normalised action units
  critic: [128, 128]
  critic_warmup: 2000000
  bc_coef: 1.0
  bc_until: 0.3
  bc_steps: 4
hyperparams:
  n_steps: 32
  batch_size: 8192
  n_epochs: 4
  learning_rate: 0.0001
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
normalize: {norm_obs: false, norm_reward: true, clip_obs: 10.0, gamma: 0.99}
eval: {freq: 1000000, episodes: 500, seed: 5000, difficulty: 1.0}
env: {}

# PPO started from the DAgger student: `morph-gym train ppo --config
# configs/train/ppo_from_dagger.yaml --seed 0 --out runs/ppo_from_dagger/seed_0` (docs/rl.md);
# checkpoints/ppo_from_dagger is that run's best/ with its config.yaml, progress.csv, run.json.
# The actor is the single-network all-tier DAgger student's network (checkpoints/
# dagger_tiers_single: docs/imitation.md; PPO starts from one network, not from the ensemble
# checkpoints/dagger_tiers; its fixed input standardisation as the features
# layer, the action de-standardisation folded into the last layer) with a small exploration
# noise; for the first 1M env-steps only the critic learns, and each later update is followed by
# behaviour-cloning steps toward the student with a weight falling to zero at the end of the run.
# A student tolerates little action noise (checkpoints/dagger on seeds 5000..5299, Gaussian noise on its
# actions: std 0.02 -> 93.8 % passable, 0.05 -> 83.8 %, 0.2 -> 8.3 %): std 0.03 here, and small,
# KL-limited steps (with std 0.2 and lr 1e-4 PPO unlearned the student: docs/rl.md).
# Fine-tuning trains on a collision penalty of 50 instead of the task's 10: with 10, PPO traded
# collisions for speed once the behaviour-cloning term had faded (97.2 % -> 86.5 % passable on
# validation, docs/rl.md); starting from the student, the hover-in-front optimum that a heavy
# penalty causes from scratch is not in reach. Validation measures the task itself (eval.env), on
# seeds 8000..8499: the student's DAgger rollouts flew 5000..6999.
# Against ppo.yaml: the network and the init block, no observation normalisation (the student's
# is fixed), no curriculum (the student already flies the full task), the budget.
algo: ppo
torch_threads: 1
n_envs: 1024
total_timesteps: 10000000
policy: MlpPolicy
init:
  student: checkpoints/dagger_tiers_single
  log_std_init: -3.5            # std 0.03 in normalised action units
  critic: [128, 128]
  critic_warmup: 1000000
  bc_coef: 1.0
  bc_until: 1.0
  bc_steps: 4
hyperparams:
  n_steps: 32
  batch_size: 8192
  n_epochs: 4
  learning_rate: 0.00003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.1
  target_kl: 0.01
  ent_coef: 0.0
  max_grad_norm: 0.5
normalize: {norm_obs: false, norm_reward: true, clip_obs: 10.0, gamma: 0.99}
eval: {freq: 1000000, episodes: 500, seed: 8000, difficulty: 1.0, env: {}}
env: {overrides: {reward: {collision: 50.0}}}

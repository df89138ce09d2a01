# PPO on MorphEntrance-v0. `morph-gym train ppo --config configs/train/ppo.yaml`
# The same values for rl-zoo3: configs/rlzoo/ppo.yml (docs/rl.md).
# Sized for the batched simulator (docs/rl.md, "Training throughput"): 1024 envs stepped by one
# compiled call, 32 steps each per update (32,768 transitions), small networks, few epochs.
# The curriculum starts from openings wider than the X configuration (difficulty 0) and reaches the
# full randomisation at 40 % of the run. Half of the training episodes are impassable at full
# difficulty (the task has 20 %): with the task's share PPO learns to stop much later
# (configs/train/ppo_task_share.yaml, docs/rl.md). Validation measures the task itself (eval.env).
algo: ppo
torch_threads: 1             # see baselines/rl.py
n_envs: 1024
total_timesteps: 50000000
policy: MlpPolicy
policy_kwargs:
  net_arch: {pi: [64, 64], vf: [64, 64]}
  log_std_init: -0.5
hyperparams:
  n_steps: 32                 # 1024 x 32 = 32,768 transitions per update
  batch_size: 8192
  n_epochs: 4
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, gamma: 0.99}
curriculum: {start: 0.0, end: 1.0, fraction: 0.4}
eval: {freq: 1000000, episodes: 500, seed: 5000, difficulty: 1.0, env: {}}
env: {overrides: {randomization: {impassable_share: 0.5}}}

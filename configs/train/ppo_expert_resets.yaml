# PPO with expert-state resets (Nair et al. 2018; "reset to demonstration states"): half of the
# training episodes start from a state the NMPC expert visited, so the policy sees the wall
# approach, the fold and the passage from the first update on, not only after learning to get
# there. Everything else is configs/train/ppo.yaml (curriculum included); evaluation always starts
# from the scenarios' real starts.
# Start states: `MINARI_DATASETS_PATH=data/rl morph-gym dataset --episodes 200 --seed 4000
#   --snapshots --dataset-id morph/nmpc-states-4000-v0` (a Minari dataset with the expert's full
#   simulator state at every step).
# `morph-gym train ppo --config configs/train/ppo_expert_resets.yaml --seed 0`
algo: ppo
torch_threads: 1
n_envs: 32
total_timesteps: 1000000
policy: MlpPolicy
policy_kwargs:
  net_arch: {pi: [256, 256], vf: [256, 256]}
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
normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, gamma: 0.99}
curriculum: {start: 0.0, end: 1.0, fraction: 0.8}
start_states: {dataset: morph/nmpc-states-4000-v0, root: data/rl, probability: 0.5}
eval: {freq: 100000, episodes: 50, seed: 5000, difficulty: 1.0}
env: {}

# SAC on MorphEntrance-v0 (rl-zoo style). `morph-gym train sac --config configs/train/sac.yaml`
# The same values for rl-zoo3: configs/rlzoo/sac.yml (docs/rl.md).
# Many envs for the batched simulator: 64 transitions per vector step, 8 gradient steps of 256
# samples each (update-to-data 0.125; about 1,000 env-steps/s on one core here). Curriculum,
# impassable share and validation as PPO's (configs/train/ppo.yaml).
# With these one-step returns SAC stops before every wall on all three seeds (docs/rl.md, "SAC
# from scratch: what changes it"); with 5-step returns (configs/train/sac_nstep.yaml) one seed of
# four passes.
algo: sac
torch_threads: 1             # see baselines/rl.py
n_envs: 64
total_timesteps: 3000000
policy: MlpPolicy
policy_kwargs: {net_arch: [128, 128]}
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
normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
curriculum: {start: 0.0, end: 1.0, fraction: 0.4}
eval: {freq: 250000, episodes: 500, seed: 5000, difficulty: 1.0, env: {}}
env: {overrides: {randomization: {impassable_share: 0.5}}}

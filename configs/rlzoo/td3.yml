# rl-zoo3 hyperparameters for TD3 on MorphEntrance-v0, the values of configs/train/td3.yaml.
#   python -m rl_zoo3.train --algo td3 --env MorphEntrance-v0 --gym-packages morph_gym \
#     -conf configs/rlzoo/td3.yml --num-threads 1 --seed 0
# rl-zoo3 steps n_envs Python envs in a DummyVecEnv, not the native batched env of
# `morph-gym train` (docs/rl.md); the curriculum is the same callback.
MorphEntrance-v0:
  n_envs: 64
  n_timesteps: !!float 3e6
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-3
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 8           # 8 updates per 64 transitions (update-to-data 0.125)
  policy_delay: 2
  noise_type: 'normal'        # Gaussian exploration noise (std, action units)
  noise_std: 0.1
  normalize: "dict(norm_obs=True, norm_reward=False, clip_obs=10.0)"
  policy_kwargs: "dict(net_arch=[128, 128])"
  # half of the training episodes impassable, as td3.yaml (rl-zoo3's evaluation env keeps the
  # task's own distribution unless --eval-env-kwargs says otherwise)
  env_kwargs: {overrides: {randomization: {impassable_share: 0.5}}}
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  callback:
    - morph_gym_baselines.rl.CurriculumCallback:
        start: 0.0
        end: 1.0
        fraction: 0.4

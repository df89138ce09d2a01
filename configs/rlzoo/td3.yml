# rl-zoo3 hyperparameters for TD3 on MorphEntrance-v0, the values of configs/train/td3.yaml.
#   python -m rl_zoo3.train --algo td3 --env MorphEntrance-v0 --gym-packages morph_gym \
#     -conf configs/rlzoo/td3.yml --num-threads 1 --seed 0
MorphEntrance-v0:
  n_envs: 4
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-3
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1           # 1 update per 4 transitions (update-to-data 0.25)
  policy_delay: 2
  noise_type: 'normal'        # Gaussian exploration noise (std, action units)
  noise_std: 0.1
  normalize: "dict(norm_obs=True, norm_reward=False, clip_obs=10.0)"
  policy_kwargs: "dict(net_arch=[256, 256])"
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  callback:
    - morph_gym_baselines.rl.CurriculumCallback:
        start: 0.0
        end: 1.0
        fraction: 0.8

# rl-zoo3 hyperparameters for SAC on MorphEntrance-v0, the values of configs/train/sac.yaml.
#   python -m rl_zoo3.train --algo sac --env MorphEntrance-v0 --gym-packages morph_gym \
#     -conf configs/rlzoo/sac.yml --num-threads 1 --seed 0
MorphEntrance-v0:
  n_envs: 4
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  learning_rate: !!float 3e-4
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1           # 1 update per 4 transitions (update-to-data 0.25)
  ent_coef: 'auto'
  normalize: "dict(norm_obs=True, norm_reward=False, clip_obs=10.0)"
  policy_kwargs: "dict(net_arch=[256, 256])"
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  callback:
    - morph_gym_baselines.rl.CurriculumCallback:
        start: 0.0
        end: 1.0
        fraction: 0.8

# rl-zoo3 hyperparameters for PPO on MorphEntrance-v0, the values of configs/train/ppo.yaml.
#   python -m rl_zoo3.train --algo ppo --env MorphEntrance-v0 --gym-packages morph_gym \
#     -conf configs/rlzoo/ppo.yml --num-threads 1 --seed 0
# rl-zoo3 steps n_envs Python envs in a DummyVecEnv, not the native batched env of
# `morph-gym train` (at 1024 envs that is much slower: docs/rl.md); the curriculum is the same
# callback.
MorphEntrance-v0:
  n_envs: 1024
  n_timesteps: !!float 5e7
  policy: 'MlpPolicy'
  n_steps: 32                 # 1024 x 32 = 32,768 transitions per update
  batch_size: 8192
  n_epochs: 4
  learning_rate: !!float 3e-4
  gamma: 0.99                 # rl-zoo3 also gives it to VecNormalize
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5)"
  # half of the training episodes impassable, as ppo.yaml (rl-zoo3's evaluation env keeps the
  # task's own distribution unless --eval-env-kwargs says otherwise)
  env_kwargs: {overrides: {randomization: {impassable_share: 0.5}}}
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  callback:
    - morph_gym_baselines.rl.CurriculumCallback:
        start: 0.0
        end: 1.0
        fraction: 0.4

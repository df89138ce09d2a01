# SAC at TD3's learning rate: `morph-gym train sac --config configs/train/sac_lr.yaml --seeds 0 1 2
# --out runs/sac_lr` (docs/rl.md, "SAC and TD3").
# Against sac.yaml: learning_rate 0.001 (configs/train/td3.yaml's) instead of 0.0003 for the
# actor, the critics and the entropy coefficient.
extends: sac.yaml
hyperparams:
  learning_rate: 0.001

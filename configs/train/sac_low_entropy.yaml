# SAC with a lower entropy target: `morph-gym train sac --config configs/train/sac_low_entropy.yaml
# --seeds 0 1 2 --out runs/sac_low_entropy` (docs/rl.md, "SAC and TD3").
# Against sac.yaml: the target entropy is -3 nats per action dimension instead of SB3's default
# of -1 (-7 for the 7-dim action), so the learned exploration noise is about e^-2 of the default's.
# With the default the trained policy's pre-tanh std is 0.18-0.52 per dimension, and the reward
# study (docs/rl.md) measures that at action noise 0.3 passing pays no more than stopping.
extends: sac.yaml
hyperparams:
  target_entropy: -21.0

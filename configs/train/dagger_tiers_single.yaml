# The single-network all-tier DAgger student checkpoints/dagger_tiers_single, the actor
# configs/train/ppo_from_dagger.yaml starts from: `morph-gym train dagger --config
# configs/train/dagger_tiers_single.yaml --out checkpoints/dagger_tiers_single --seed 0` (47 min
# here). The recipe of dagger_tiers.yaml with 25 iterations, the tight tier twice in the cycle
# (32 tight episodes per iteration, 16 of each other tier) and the best validated iterate kept
# (iteration 22); its DAgger rollouts fly seeds 5000..6999.
extends: dagger_tiers.yaml
dagger:
  iterations: 25
  tier_weights: {tight: 2}
  save_iterates: false

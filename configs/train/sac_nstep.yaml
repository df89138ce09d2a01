# SAC with 5-step returns: `morph-gym train sac --config configs/train/sac_nstep.yaml --seeds 0 1 2
# --out runs/sac_nstep` (docs/rl.md, "SAC and TD3").
# Against sac.yaml: each critic target sums 5 rewards before it bootstraps (SB3's n_steps, its
# NStepReplayBuffer), so the pass and goal bonuses reach the states before the wall in a fifth
# of the backups. Seed 0 passes (checkpoints/sac_nstep); seeds 1-3 stop before every wall.
extends: sac.yaml
hyperparams:
  n_steps: 5

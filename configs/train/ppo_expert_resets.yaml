# PPO with expert-state resets (Nair et al. 2018; "reset to demonstration states"): half of the
# training episodes start from a state the NMPC expert visited, so the policy sees the wall
# approach, the fold and the passage from the first update on, not only after learning to get
# there. Everything else is configs/train/ppo.yaml (curriculum included; this file states only
# the difference); evaluation always starts
# from the scenarios' real starts.
# Start states: `MINARI_DATASETS_PATH=data/rl morph-gym dataset --episodes 200 --seed 4000
#   --snapshots --dataset-id morph/nmpc-states-4000-v0` (a Minari dataset with the expert's full
#   simulator state at every step).
# `morph-gym train ppo --config configs/train/ppo_expert_resets.yaml --seed 0`
extends: ppo.yaml
start_states: {dataset: morph/nmpc-states-4000-v0, root: data/rl, probability: 0.5}

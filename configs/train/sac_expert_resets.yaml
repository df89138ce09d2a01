# SAC with expert-state resets: `morph-gym train sac --config configs/train/sac_expert_resets.yaml
# --seeds 0 1 2 --out runs/sac_expert_resets` (docs/rl.md, "SAC and TD3").
# Against sac.yaml: half of the training episodes start from a state the NMPC expert visited
# (its full simulator state; the expert is never queried while training), the start states of
# configs/train/ppo_expert_resets.yaml. Evaluation always starts from the scenarios' real starts.
# Start states: `MINARI_DATASETS_PATH=data/rl morph-gym dataset --episodes 200 --seed 4000
#   --snapshots --dataset-id morph/nmpc-states-4000-v0`
extends: sac.yaml
start_states: {dataset: morph/nmpc-states-4000-v0, root: data/rl, probability: 0.5}

# SAC trained on the task's share of impassable openings: `morph-gym train sac --config
# configs/train/sac_task_share.yaml --seeds 0 1 2 --out runs/sac_task_share` (docs/rl.md, "SAC
# and TD3").
# Against sac.yaml: randomization.impassable_share 0.2 (the task's, configs/env/default.yaml)
# instead of the 0.5 every RL config trains on. The reward study (docs/rl.md, table reward-mix)
# measures why: before a policy can tell the openings apart it chooses between stopping before
# every wall and going for every opening, and at a share of 0.5 stopping returns more (20.6
# against 19.5, discounted), at 0.2 going does (29.4 against 15.5).
extends: sac.yaml
env: {overrides: {randomization: {impassable_share: 0.2}}}

# SAC with the expert's demonstrations in its replay and LayerNorm critics, the two ingredients of
# RLPD (Ball et al., ICML 2023): `morph-gym train sac --config configs/train/sac_prior_ln.yaml
# --seeds 0 1 2 --out runs/sac_prior_ln` (docs/rl.md).
# Against sac_prior.yaml: every hidden layer of both critics normalised (policy:
# LayerNormMlpPolicy, baselines/critics.py); the actor, the replay mix and the budget are the same.
extends: sac_prior.yaml
policy: LayerNormMlpPolicy

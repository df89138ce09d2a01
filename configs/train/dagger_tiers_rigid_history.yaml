# The all-tier rigid-body student with a memory (docs/model_gap.md): `morph-gym train dagger
# --config configs/train/dagger_tiers_rigid_history.yaml --out runs/dagger_tiers_rigid_history
# --seed 0`.
# Against dagger_tiers_rigid.yaml:
# - network.history: the velocity, attitude and last command of the observations 1, 2, 3, 5 and
#   8 steps back (0.05-0.4 s) are extra inputs (morph_gym_baselines.history), the raw material
#   of what the expert keeps and the one-observation student lacks: the commands still in flight
#   behind the latency, and how the vehicle answers its thrust (the randomised noisy tier's
#   heavier or weaker vehicles);
# - the network's input differs from checkpoints/dagger_tiers_single's, so the learner starts
#   afresh: iteration 0 fits the tier datasets (rows of each episode in order, so the memory's
#   inputs are those of the episode), then 20 DAgger iterations on the rigid body, the best on
#   validation kept (seeds 6000..: every training seed is < 10000).
extends: dagger_tiers_rigid.yaml
network:
  history: {lags: [1, 2, 3, 5, 8]}
dagger:
  iterations: 20
  init: null

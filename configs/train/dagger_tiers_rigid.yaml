# The all-tier student on the rigid-body vehicle (docs/model_gap.md): `morph-gym train dagger
# --config configs/train/dagger_tiers_rigid.yaml --out runs/dagger_tiers_rigid --seed 0`.
# Against dagger_tiers.yaml:
# - every tier flies dynamics.model: rigid_body (rollouts and validation), the noisy tier with
#   its randomised vehicle (masses, inertia, motor constant, latency);
# - the labeller is the rigid-body expert (configs/nmpc/rigid_body.yaml: it predicts over the
#   commands the vehicle was given, so its labels hold on the learner's states, and adapts its
#   thrust to the vehicle it flies);
# - the learner starts from checkpoints/dagger_tiers_single (the paper-model student: its network
#   and normalisation) and its data, and DAgger corrects it on the rigid body's states for 16
#   iterations, seeds 6000.. (every training seed is < 10000: the benchmark holds out 10000..).
extends: dagger_tiers.yaml
env: {overrides: {dynamics: {model: rigid_body}}}
expert_options: {config: rigid_body, new_episode_on_command: false}
dagger:
  seed: 6000
  iterations: 16
  init: checkpoints/dagger_tiers_single

# DAgger on the NMPC expert, ONE small network: `morph-gym train dagger --config
# configs/train/dagger.yaml --seed 0` reproduces checkpoints/dagger (docs/imitation.md).
# Iteration 0 is BC on the expert data; iterations 1.. roll out the beta-mixture, the expert
# labels every visited state, the learner is trained on the aggregate. A single observation costs
# one call of the compiled forward pass (morph_gym_baselines.inference), 3-10 us.
# Differences from dagger_3x256.yaml (the 3x256 networks of checkpoints/dagger_3net and
# dagger_12net), and why:
# - network 3x128: 8 us per compiled pass where it was chosen (AMD EPYC, whose 512 kB L2 cache
#   the 3x256 network's 560 kB of weights did not fit: ~20 us); 2x256 was tried too
#   (docs/imitation.md);
# - the initial data adds the states the 12-network DAgger ensemble visits, labelled by the
#   expert (`MINARI_DATASETS_PATH=data/minari morph-gym dataset --episodes 400 --seed 2000
#   --behaviour dagger:checkpoints/dagger_12net --dataset-id morph/rti-ens12-2000-v0`);
# - more DAgger episodes (10 x 80) and one network at the end (ensemble_last: 1).
# Every training seed is < 10000: the benchmark holds out 10000..10499, validation is 9000.. .
expert: nmpc
env: {}
dataset:
  id: [morph/rti-dart-0-v0, morph/rti-dart-200-v0, morph/rti-ens12-2000-v0]   # DART + ensemble
  root: data/minari
  episodes: 800
  seed: 0
  save: null
network:
  hidden: [128, 128, 128]
  activation: tanh
training:
  lr: 1.0e-3
  weight_decay: 0.0
  batch_size: 512
  epochs: 200
  val_fraction: 0.1
  patience: 20
  threads: 1
  mirror: false
eval:
  episodes: 100
  seed: 9000
dagger:
  iterations: 10
  episodes_per_iteration: 80
  seed: 3000                    # iteration i uses seeds 3000 + (i-1)*80 + k
  epochs_per_iteration: 30
  beta: {schedule: exponential, start: 0.5, decay: 0.5}
  fallback: {enabled: true, max_deviation: 0.6, min_clearance: 0.03}
  save_data: null               # a Minari id: also write the relabelled DAgger episodes
  ensemble_last: 1

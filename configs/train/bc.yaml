# Behaviour cloning of the NMPC expert: `morph-gym train bc --config configs/train/bc.yaml`
# (morph_gym_baselines.imitation.train("bc", cfg, out_dir, seed)). Keys are checked against
# morph_gym_baselines.imitation.DEFAULTS; an unknown key raises. Every training seed is < 10000: the
# benchmark holds out 10000..10499.
expert: nmpc                  # nmpc (morph_gym.nmpc.NMPCPolicy) | scripted (PD controller, tests)
env: {}                       # gym.make("MorphEntrance-v0", **env), e.g. {overrides: {...}}
dataset:                      # Minari datasets (morph_gym_baselines.dataset)
  id: [morph/rti-dart-0-v0, morph/rti-dart-200-v0]   # ids (joined in this order) or local folders
  root: data/minari           # the folder holding the ids (as MINARI_DATASETS_PATH); null: that
                              # variable, else ~/.minari/datasets
  episodes: 400               # the first 400 episodes of the ids
  seed: 0                     # without an id: record `episodes` expert episodes from this seed
  save: null                  # without an id: the Minari id to write that recording to
network:
  hidden: [256, 256, 256]
  activation: tanh            # tanh | relu | elu
training:
  lr: 1.0e-3                  # Adam
  weight_decay: 0.0
  batch_size: 512
  epochs: 300
  val_fraction: 0.1           # share of the *episodes* held out for validation
  patience: 25                # early stopping: epochs without a better validation loss
  threads: 1                  # torch threads (the machine is shared)
  mirror: false               # add the mirror image (y -> -y) of every state (a symmetry)
eval:                         # closed-loop validation rollouts after training (learner alone)
  episodes: 100
  seed: 9000                  # seeds 9000..9099: disjoint from training and benchmark seeds

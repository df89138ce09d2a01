# Behaviour cloning of the NMPC expert: `morph-gym train bc --config configs/train/bc.yaml`
# (morph_gym_baselines.imitation.train("bc", cfg, out_dir, seed)). Keys are checked against
# morph_gym_baselines.imitation.DEFAULTS; an unknown key raises. Every training seed is < 10000: the
# benchmark holds out 10000..10499.
expert: nmpc                  # nmpc (morph_gym.nmpc.NMPCPolicy) | scripted (PD controller, tests)
env: {}                       # gym.make("MorphEntrance-v0", **env), e.g. {overrides: {...}}
dataset:
  path: data/il/rti_dart_*.npz    # file or glob of pieces (joined by seed); recorded if none
  episodes: 400               # expert episodes (seeds seed .. seed + episodes - 1)
  seed: 0
  save: null                  # where to write a freshly recorded dataset (default: path)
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

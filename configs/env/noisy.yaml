# Task tier "noisy" (MorphEntranceNoisy-v0): the standard task observed through Gaussian noise
# (std 0.01 in observation units on every entry) with the attitude time constants drawn within
# +-30 % of nominal at every reset.
extends: default.yaml

noise:
  observation_std: 0.01
  tau_spread: 0.3

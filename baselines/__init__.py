"""Baseline controllers (RL and imitation learning) for morph-gym."""

"""The geometry-aware NMPC expert (docs/model.md, section 9; docs/nmpc.md).

``NMPCPolicy(env)`` is the default expert (``configs/nmpc/exact.yaml``: the paper's cost with the
exact geometry constraint); ``NMPCPolicy(env, formulation="paper")`` is the faithful paper scheme.
Backends: SQP real-time iteration with HPIPM (the default), CasADi IPOPT / fatrop (multiple
shooting) and alpaqa PANOC (single shooting, ALM).
"""

from morph_gym.nmpc.config import NMPCConfig, load_nmpc_config, nmpc_config_path
from morph_gym.nmpc.policy import NMPCPolicy, clear_backend_cache, obs_to_problem

__all__ = ["NMPCPolicy", "NMPCConfig", "load_nmpc_config", "nmpc_config_path", "obs_to_problem",
           "clear_backend_cache"]

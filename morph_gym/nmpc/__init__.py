"""The geometry-aware NMPC expert (Papadimitriou et al., ECC 2021, sec. 2; docs/nmpc.md).

``NMPCPolicy(env)`` is the default expert (``configs/nmpc/exact.yaml``: the paper's cost with the
exact geometry constraint); ``NMPCPolicy(env, formulation="paper")`` is the faithful paper scheme
(``configs/nmpc/paper.yaml``). Backends: SQP real-time iteration with HPIPM, CasADi IPOPT / fatrop
(multiple shooting) and alpaqa PANOC (single shooting, ALM).
"""

from morph_gym.nmpc.config import NMPCConfig, load_nmpc_config, nmpc_config_path
from morph_gym.nmpc.policy import NMPCPolicy, clear_backend_cache, obs_to_problem

__all__ = ["NMPCPolicy", "NMPCConfig", "load_nmpc_config", "nmpc_config_path", "obs_to_problem",
           "clear_backend_cache"]

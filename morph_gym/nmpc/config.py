"""NMPC settings: YAML files under ``configs/nmpc/``, keyword overrides, strict validation.

Only controller settings live here (formulation, solver, horizon, weights, solver options). Every
physical constant (gravity, drag, attitude lag, arm geometry, actuator limits) comes from the env's
:class:`~morph_gym.params.EnvConfig`, so the controller and the simulator share one model.

Every value, solver options included, is set in ``configs/nmpc/exact.yaml`` (the base of every
NMPC config); another file states only its differences (``extends: exact.yaml``). Loading and
merging follow :mod:`morph_gym.config`: an unknown key raises naming its dotted path.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Mapping

import numpy as np

from morph_gym.config import deep_merge, load_layered, packaged_config, resolve_config_file
from morph_gym.nmpc.estimator import ObservationFilter

__all__ = ["NMPCConfig", "load_nmpc_config", "nmpc_config_path", "backend_options", "check_pair",
           "FORMULATIONS", "SOLVERS", "OPTION_TYPES", "UNSUPPORTED"]

FORMULATIONS = ("paper", "exact")
SOLVERS = ("ipopt", "fatrop", "panoc", "rti")

# The options each backend reads and their types. Their values live only in the YAML files.
OPTION_TYPES: dict[str, dict[str, type]] = {
    "ipopt": {"max_iter": int, "tol": float, "acceptable_tol": float, "acceptable_iter": int,
              "mu_init": float, "mu_strategy": str, "linear_solver": str,
              "warm_start_bound_push": float, "warm_start_mult_bound_push": float},
    "fatrop": {"max_iter": int, "tol": float, "mu_init": float},
    "panoc": {"tolerance": float, "dual_tolerance": float, "max_iter": int, "alm_max_iter": int,
              "initial_penalty": float, "penalty_update_factor": float, "lbfgs_memory": int,
              "symbolic": str},
    "rti": {"sqp_iter": int, "cold_iter": int, "step_tol": float, "u0_tol": float,
            "iter_budget": int, "mode": str,
            "tol": float,
            "iter_max": int, "mu0": float, "qp_warm_start": int, "screen": float,
            "regularization": float, "soft": float, "soft2": float},
}

# (formulation, solver) pairs that do not fly the paper scenarios: why, and what to use instead
# (measured: docs/nmpc.md, "Formulation x solver"). Remove an entry to try the pair anyway.
UNSUPPORTED: dict[tuple[str, str], str] = {
    ("exact", "panoc"): "PANOC does not solve the exact formulation within the time limit (most "
                        "solves stop at timeout and the vehicle does not reach the first "
                        "entrance); use solver rti (exact.yaml's), fatrop or ipopt",
    ("paper", "rti"): "one Gauss-Newton QP a step does not hold the paper's penalty products (the "
                      "vehicle crosses openings while wider than they are and flies through an "
                      "impassable one); use solver fatrop (paper.yaml's), ipopt or panoc, or formulation "
                      "exact with rti",
}

_WHAT = "NMPC config"
_KEYS = ("formulation", "solver", "horizon", "ts", "weights", "paper", "exact", "solver_options",
         "timeout", "warm_start", "warm_start_duals", "codegen", "accept_feasible",
         "feasibility_tol", "new_episode_on_command", "latency_steps", "thrust_adaptation")


def nmpc_config_path(name: str = "exact") -> Path:
    """Path of a packaged NMPC config (``configs/nmpc/<name>.yaml``)."""
    return packaged_config("nmpc", name)


def _resolve(name: str | Path, here: Path | None = None) -> Path:
    return resolve_config_file(name, "nmpc", here)


def _weights(d: Mapping[str, Any]) -> dict[str, Any]:
    s = [float(x) for x in d["state"]]
    if len(s) != 8 or min(s) < 0:
        raise ValueError(f"weights.state: expected 8 non-negative numbers, got {d['state']}")
    c = [float(x) for x in d["centre"]]
    if len(c) != 3 or min(c) < 0:
        raise ValueError(f"weights.centre: expected 3 non-negative numbers, got {d['centre']}")
    for k in ("input", "rate"):
        if set(d[k]) != {"roll", "pitch", "thrust", "arms"}:
            raise ValueError(f"weights.{k}: expected keys roll, pitch, thrust, arms")
    return d


def _option(solver: str, key: str, value: Any) -> Any:
    """``value`` checked against :data:`OPTION_TYPES` (an int is a valid float)."""
    kind = OPTION_TYPES[solver][key]
    where = f"solver_options.{solver}.{key}"
    if kind is str:
        if not isinstance(value, str):
            raise ValueError(f"{where}: expected a string, got {value!r}")
        return value
    if isinstance(value, str):
        hint = " (YAML reads 1.0e4 as a string: write 1.0e+4)" if "e" in value.lower() else ""
        raise ValueError(f"{where}: expected a number, got the string {value!r}{hint}")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where}: expected a number, got {value!r}")
    if kind is int and int(value) != value:
        raise ValueError(f"{where}: expected an integer, got {value!r}")
    return kind(value)


def _solver_options(d: Mapping[str, Any], solver: str) -> dict[str, dict[str, Any]]:
    """Every section checked: known solvers, known keys, the right types; the selected solver's
    section complete (the backends have no defaults of their own)."""
    if not isinstance(d, Mapping):
        raise ValueError(f"solver_options: expected a mapping, got {d!r}")
    out = {}
    for s, opts in d.items():
        if s not in OPTION_TYPES:
            raise ValueError(f"solver_options.{s}: unknown solver (expected one of {SOLVERS})")
        if not isinstance(opts, Mapping):
            raise ValueError(f"solver_options.{s}: expected a mapping, got {opts!r}")
        for k in opts:
            if k not in OPTION_TYPES[s]:
                raise ValueError(f"solver_options.{s}.{k}: unknown option (the {s} backend reads "
                                 f"{sorted(OPTION_TYPES[s])})")
        out[s] = {k: _option(s, k, v) for k, v in opts.items()}
    missing = sorted(set(OPTION_TYPES[solver]) - set(out.get(solver, {})))
    if missing:
        raise ValueError(f"solver_options.{solver}: missing {missing} (every option is set in "
                         f"configs/nmpc/exact.yaml)")
    return out


def check_pair(formulation: str, solver: str) -> None:
    """``ValueError`` saying why and what to use instead if the pair is in :data:`UNSUPPORTED`."""
    why = UNSUPPORTED.get((formulation, solver))
    if why:
        raise ValueError(f"solver: {solver} with the {formulation} formulation is not supported: "
                         f"{why}")


def backend_options(cfg: "NMPCConfig", solver: str) -> dict[str, Any]:
    """The options of ``solver`` in ``cfg``, checked again where a backend is built (a config
    made without :meth:`NMPCConfig.from_dict` is checked too): ``ValueError`` naming
    ``solver_options.<solver>.<key>`` on a missing, unknown or ill-typed option."""
    return _solver_options({solver: cfg.solver_options.get(solver, {})}, solver)[solver]


@dataclass(frozen=True)
class NMPCConfig:
    """Validated NMPC settings (see ``configs/nmpc/exact.yaml`` for every key and its meaning)."""

    formulation: Literal["paper", "exact"]
    solver: Literal["ipopt", "fatrop", "panoc", "rti"]
    horizon: int
    ts: float
    weights: dict[str, Any]
    paper: dict[str, Any]
    exact: dict[str, Any]
    solver_options: dict[str, dict[str, Any]]
    timeout: float
    warm_start: bool
    warm_start_duals: bool
    codegen: bool
    accept_feasible: bool
    feasibility_tol: float
    new_episode_on_command: bool
    latency_steps: int
    thrust_adaptation: float = 0.0
    source: str = field(default="", compare=False)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], source: str = "") -> "NMPCConfig":
        """Validate a complete mapping (as :func:`load_nmpc_config` builds it)."""
        # a config recorded before the thrust adaptation existed: off
        d = {"thrust_adaptation": 0.0, **d}
        missing = [k for k in _KEYS if k not in d]
        if missing:
            raise ValueError(f"{_WHAT}: missing keys {missing}")
        unknown = sorted(set(d) - set(_KEYS))
        if unknown:
            raise ValueError(f"{unknown[0]}: unknown key (expected one of {sorted(_KEYS)})")
        if d["formulation"] not in FORMULATIONS:
            raise ValueError(f"formulation: expected one of {FORMULATIONS}, "
                             f"got {d['formulation']!r}")
        if d["solver"] not in SOLVERS:
            raise ValueError(f"solver: expected one of {SOLVERS}, got {d['solver']!r}")
        check_pair(d["formulation"], d["solver"])
        n = d["horizon"]
        if isinstance(n, bool) or int(n) != n or n < 2:
            raise ValueError(f"horizon: expected an integer >= 2, got {n!r}")
        ts = float(d["ts"])
        if not ts > 0:
            raise ValueError(f"ts: must be positive, got {ts}")
        room = float(d["exact"]["margin_room"])
        if not 0.0 <= room < 1.0:
            raise ValueError(f"exact.margin_room: must be in [0, 1), got {room}")
        noise_room = float(d["exact"]["noise_room"])
        if not 0.0 <= noise_room < 1.0 - room:
            raise ValueError(f"exact.noise_room: must be in [0, 1 - exact.margin_room), got "
                             f"{noise_room}")
        if not float(d["exact"]["noise_margin"]) >= 0.0:
            raise ValueError(f"exact.noise_margin: must be >= 0, got "
                             f"{d['exact']['noise_margin']}")
        ObservationFilter(d["exact"]["filter"])         # raises naming exact.filter.<key>
        lat = d["latency_steps"]
        if isinstance(lat, bool) or not isinstance(lat, (int, np.integer)) or lat < 0:
            raise ValueError(f"latency_steps: expected an integer >= 0, got {lat!r}")
        lat = int(lat)
        gain = d["thrust_adaptation"]
        if isinstance(gain, bool) or not isinstance(gain, (int, float)) \
                or not 0.0 <= float(gain) < 1.0:
            raise ValueError(f"thrust_adaptation: expected a gain in [0, 1), got {gain!r}")
        if not float(d["timeout"]) > 0:
            raise ValueError(f"timeout: must be positive, got {d['timeout']}")
        return cls(formulation=d["formulation"], solver=d["solver"], horizon=int(n), ts=ts,
                   weights=_weights(d["weights"]), paper=dict(d["paper"]), exact=dict(d["exact"]),
                   solver_options=_solver_options(d["solver_options"], d["solver"]),
                   timeout=float(d["timeout"]), warm_start=bool(d["warm_start"]),
                   warm_start_duals=bool(d["warm_start_duals"]),
                   accept_feasible=bool(d["accept_feasible"]),
                   feasibility_tol=float(d["feasibility_tol"]),
                   new_episode_on_command=bool(d["new_episode_on_command"]),
                   latency_steps=lat, thrust_adaptation=float(gain),
                   codegen=bool(d["codegen"]), source=source)

    def to_dict(self) -> dict[str, Any]:
        return {"formulation": self.formulation, "solver": self.solver, "horizon": self.horizon,
                "ts": self.ts, "weights": copy.deepcopy(self.weights),
                "paper": dict(self.paper), "exact": dict(self.exact),
                "solver_options": copy.deepcopy(self.solver_options), "timeout": self.timeout,
                "warm_start": self.warm_start, "warm_start_duals": self.warm_start_duals,
                "codegen": self.codegen, "accept_feasible": self.accept_feasible,
                "feasibility_tol": self.feasibility_tol,
                "new_episode_on_command": self.new_episode_on_command,
                "latency_steps": self.latency_steps,
                "thrust_adaptation": self.thrust_adaptation}

    def replace(self, **overrides: Any) -> "NMPCConfig":
        """A copy with (nested, strictly merged) overrides, e.g. ``cfg.replace(solver="ipopt")``;
        ``formulation`` here is one key like any other (see :func:`load_nmpc_config`)."""
        return NMPCConfig.from_dict(deep_merge(self.to_dict(), overrides), source=self.source)

    @property
    def options(self) -> dict[str, Any]:
        """Options of the selected solver (complete and type-checked)."""
        return dict(self.solver_options[self.solver])


def load_nmpc_config(path: str | Path | None = None, **overrides: Any) -> NMPCConfig:
    """Load an :class:`NMPCConfig`: ``configs/nmpc/exact.yaml`` (every key), then ``path`` (a
    YAML file or a packaged name such as ``"paper"``, with its ``extends:`` chain) merged over it,
    then the keyword overrides.

    Without ``path``, ``formulation="paper"`` selects the packaged file of that formulation
    (``configs/nmpc/paper.yaml``) and the other overrides merge on top of it; with ``path``,
    ``formulation`` is an override like any other key.
    """
    base = nmpc_config_path("exact")
    data = load_layered(base, _WHAT, resolve=_resolve)
    source = str(base)
    if path is None and "formulation" in overrides:
        form = overrides["formulation"]
        if form not in FORMULATIONS:
            raise ValueError(f"formulation: expected one of {FORMULATIONS}, got {form!r}")
        path = form
    if path is not None:
        p = _resolve(path)
        layered = load_layered(p, _WHAT, resolve=_resolve)
        try:
            data = deep_merge(data, layered)
        except ValueError as e:
            raise ValueError(f"{_WHAT}: {p}: {e}") from None
        source = str(p)
    if overrides:
        data = deep_merge(data, overrides)
    return NMPCConfig.from_dict(data, source=source)

"""NMPC settings: YAML files under ``configs/nmpc/``, keyword overrides, strict validation.

Only controller settings live here (formulation, solver, horizon, weights, solver options). Every
physical constant (gravity, drag, attitude lag, arm geometry, actuator limits) comes from the env's
:class:`~morph_gym.params.EnvConfig`, so the controller and the simulator share one model.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Literal, Mapping

import yaml

__all__ = ["NMPCConfig", "load_nmpc_config", "nmpc_config_path", "FORMULATIONS", "SOLVERS"]

FORMULATIONS = ("paper", "exact")
SOLVERS = ("ipopt", "fatrop", "panoc", "rti")


def nmpc_config_path(name: str = "exact") -> Path:
    """Path of a packaged NMPC config (``configs/nmpc/<name>.yaml``)."""
    return Path(str(resources.files("morph_gym.configs").joinpath("nmpc", f"{name}.yaml")))


def _merge(base: dict[str, Any], over: Mapping[str, Any], where: str = "") -> dict[str, Any]:
    out = copy.deepcopy(base)
    for k, v in over.items():
        key = f"{where}{k}"
        if k not in out:
            raise ValueError(f"{key}: unknown NMPC config key (expected one of {sorted(out)})")
        if isinstance(out[k], dict) and k != "solver_options":
            if not isinstance(v, Mapping):
                raise ValueError(f"{key}: expected a mapping, got {v!r}")
            out[k] = _merge(out[k], v, key + ".")
        elif k == "solver_options":
            if not isinstance(v, Mapping):
                raise ValueError(f"{key}: expected a mapping, got {v!r}")
            for s, opts in v.items():
                if s not in SOLVERS:
                    raise ValueError(f"{key}.{s}: unknown solver (expected one of {SOLVERS})")
                out[k][s] = {**out[k].get(s, {}), **dict(opts or {})}
        else:
            out[k] = copy.deepcopy(v)
    return out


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
    source: str = field(default="", compare=False)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], source: str = "") -> "NMPCConfig":
        if d["formulation"] not in FORMULATIONS:
            raise ValueError(f"formulation: expected one of {FORMULATIONS}, "
                             f"got {d['formulation']!r}")
        if d["solver"] not in SOLVERS:
            raise ValueError(f"solver: expected one of {SOLVERS}, got {d['solver']!r}")
        n = d["horizon"]
        if isinstance(n, bool) or int(n) != n or n < 2:
            raise ValueError(f"horizon: expected an integer >= 2, got {n!r}")
        ts = float(d["ts"])
        if not ts > 0:
            raise ValueError(f"ts: must be positive, got {ts}")
        room = float(d["exact"].get("margin_room", 0.0))
        if not 0.0 <= room < 1.0:
            raise ValueError(f"exact.margin_room: must be in [0, 1), got {room}")
        if not float(d["timeout"]) > 0:
            raise ValueError(f"timeout: must be positive, got {d['timeout']}")
        return cls(formulation=d["formulation"], solver=d["solver"], horizon=int(n), ts=ts,
                   weights=_weights(d["weights"]), paper=dict(d["paper"]), exact=dict(d["exact"]),
                   solver_options={k: dict(v) for k, v in d["solver_options"].items()},
                   timeout=float(d["timeout"]), warm_start=bool(d["warm_start"]),
                   warm_start_duals=bool(d["warm_start_duals"]),
                   accept_feasible=bool(d["accept_feasible"]),
                   feasibility_tol=float(d["feasibility_tol"]),
                   codegen=bool(d["codegen"]), source=source)

    def to_dict(self) -> dict[str, Any]:
        return {"formulation": self.formulation, "solver": self.solver, "horizon": self.horizon,
                "ts": self.ts, "weights": copy.deepcopy(self.weights),
                "paper": dict(self.paper), "exact": dict(self.exact),
                "solver_options": copy.deepcopy(self.solver_options), "timeout": self.timeout,
                "warm_start": self.warm_start, "warm_start_duals": self.warm_start_duals,
                "codegen": self.codegen, "accept_feasible": self.accept_feasible,
                "feasibility_tol": self.feasibility_tol}

    def replace(self, **overrides: Any) -> "NMPCConfig":
        """A copy with (nested) overrides, e.g. ``cfg.replace(solver="ipopt")``."""
        return NMPCConfig.from_dict(_merge(self.to_dict(), overrides), source=self.source)

    @property
    def options(self) -> dict[str, Any]:
        """Options of the selected solver."""
        return dict(self.solver_options.get(self.solver, {}))


def load_nmpc_config(path: str | Path | None = None, **overrides: Any) -> NMPCConfig:
    """Load the default (``exact.yaml``), merge a (partial) YAML file over it, then overrides."""
    base = nmpc_config_path("exact")
    with open(base) as fh:
        data = yaml.safe_load(fh)
    source = str(base)
    if path is not None:
        p = Path(path)
        if not p.is_file() and not p.suffix:
            p = nmpc_config_path(str(path))        # a packaged name: "paper", "exact"
        if not p.is_file():
            raise ValueError(f"config: no such NMPC config {path}")
        with open(p) as fh:
            user = yaml.safe_load(fh) or {}
        data = _merge(data, user)
        source = str(p)
    if overrides:
        data = _merge(data, overrides)
    return NMPCConfig.from_dict(data, source=source)

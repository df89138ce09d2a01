"""Learning curves of RL runs (SB3 ``progress.csv``) as one PNG, and the budget each run needed
to reach a validation success level."""

from __future__ import annotations

import csv
import math
from pathlib import Path

from morph_gym.files import atomic_path

__all__ = ["read_progress", "validation_curve", "steps_to_reach", "plot_learning_curves",
           "CURVE_METRICS"]

# validation metrics logged by morph_gym_baselines.rl.ValidationCallback: column -> title
CURVE_METRICS = {"eval/success_passable": "success on passable openings",
                 "eval/safe_stop": "safe stops at impassable openings",
                 "eval/collision": "collisions (any failure)"}


def read_progress(run_dir: str | Path) -> dict[str, list[float]]:
    """Columns of an SB3 CSV log as float lists (blank cells become NaN)."""
    path = Path(run_dir) / "progress.csv"
    if not path.is_file():
        raise ValueError(f"run_dir: no progress.csv in {run_dir}")
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    cols: dict[str, list[float]] = {}
    for key in rows[0] if rows else []:
        cols[key] = [float(r[key]) if r.get(key) not in (None, "") else float("nan") for r in rows]
    return cols


def validation_curve(run_dir: str | Path) -> dict[str, list[float]]:
    """The validation rows of a run: ``timesteps``, ``wall_s`` and every :data:`CURVE_METRICS`
    column, one entry per evaluation (empty lists for a run logged without them)."""
    c = read_progress(run_dir)
    if "eval/timesteps" not in c:
        return {k: [] for k in ("timesteps", "wall_s", *CURVE_METRICS)}
    rows = [i for i, v in enumerate(c["eval/timesteps"]) if not math.isnan(v)]
    out = {"timesteps": [c["eval/timesteps"][i] for i in rows],
           "wall_s": [c["eval/wall_s"][i] for i in rows]}
    for key in CURVE_METRICS:
        out[key] = [c[key][i] for i in rows]
    return out


def steps_to_reach(run_dir: str | Path, level: float,
                   metric: str = "eval/success_passable") -> tuple[float, float] | None:
    """(env-steps, wall seconds) at the first validation where ``metric`` reached ``level``;
    ``None`` if it never did."""
    v = validation_curve(run_dir)
    for t, w, y in zip(v["timesteps"], v["wall_s"], v[metric]):
        if y >= level:
            return t, w
    return None


def plot_learning_curves(runs: dict[str, str | Path], output: str | Path) -> Path:
    """Validation success on passable openings, safe stops and collisions of every run, against
    environment steps (top row) and wall-clock time (bottom row)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(2, len(CURVE_METRICS), figsize=(15, 7.2), squeeze=False)
    palette = plt.cm.tab10 if len(runs) <= 10 else plt.cm.tab20
    colors = palette(np.linspace(0, 1, palette.N))
    for k, (name, run) in enumerate(runs.items()):
        v = validation_curve(run)
        for col, key in enumerate(CURVE_METRICS):
            for row, x in enumerate((np.array(v["timesteps"]), np.array(v["wall_s"]) / 60.0)):
                axes[row, col].plot(x, v[key], label=name, color=colors[k % len(colors)], lw=1.3,
                                    marker="o", ms=2)
    for col, title in enumerate(CURVE_METRICS.values()):
        for row, xlabel in enumerate(("environment steps", "wall-clock (min)")):
            ax = axes[row, col]
            ax.set_title(title, fontsize=10)
            ax.set_xlabel(xlabel)
            ax.set_ylim(-0.02, 1.02)
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="lower right")
    fig.suptitle("validation episodes (difficulty 1) during training; each run's seeds are in its "
                 "config's eval section", fontsize=11)
    fig.tight_layout()
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(output) as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)
    return output

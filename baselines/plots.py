"""Learning curves of RL runs (SB3 ``progress.csv``) as one PNG."""

from __future__ import annotations

import csv
from pathlib import Path

__all__ = ["read_progress", "plot_learning_curves"]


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


def plot_learning_curves(runs: dict[str, str | Path], output: str | Path) -> Path:
    """Success rate (training rollouts and evaluation) and return against environment steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(1, 3, figsize=(15, 3.8))
    colors = plt.cm.tab20(np.linspace(0, 1, 20))       # distinct colours for up to 20 runs
    for k, (name, run) in enumerate(runs.items()):
        c = read_progress(run)
        t = np.array(c["time/total_timesteps"])
        for ax, key in zip(axes, ["rollout/success_rate", "eval/success_rate",
                                  "rollout/ep_rew_mean"]):
            if key in c:
                y = np.array(c[key])
                ok = ~np.isnan(y)
                ax.plot(t[ok], y[ok], label=name, marker="o" if key.startswith("eval") else None,
                        ms=3, color=colors[k % 20], lw=1.2)
    for ax, title in zip(axes, ["training success rate (rollouts, curriculum difficulty)",
                                "evaluation success rate (difficulty 1)", "episode return"]):
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("environment steps")
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7, ncol=2, loc="upper left")
    fig.tight_layout()
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(output, dpi=90)
    plt.close(fig)
    return output

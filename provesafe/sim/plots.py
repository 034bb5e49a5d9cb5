"""Figures of a run (matplotlib, Agg backend): positions, speeds, gaps and lanes; the Fig. 4 curve."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .api import Trace


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_trace(trace: Trace, path: str | Path) -> Path:
    """Four panels over time: positions x [m], speeds v [m/s], gaps to the leader [m], lateral y [m]."""
    plt = _plt()
    t = np.asarray(trace.times, dtype=float)
    x = np.asarray(trace.x, dtype=float)
    v = np.asarray(trace.v, dtype=float)
    fig, axes = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    for i, spec in enumerate(trace.scenario.vehicles):
        style = "-" if spec.cls == "iv" else "--"
        axes[0].plot(t, x[:, i], style, label=f"{i} {spec.cls}")
        axes[1].plot(t, v[:, i], style)
        if trace.margin is not None and trace.distance is not None:
            gap = np.asarray(trace.margin, dtype=float)[:, i] + np.asarray(trace.distance, dtype=float)[:, i]
            axes[2].plot(t, gap, style)
        if trace.y is not None:
            axes[3].plot(t, np.asarray(trace.y, dtype=float)[:, i], style)
    for ax, label in zip(axes, ("x [m]", "v [m/s]", "gap [m]", "y [m]"), strict=True):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=4)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"{trace.scenario.name} ({'exact' if trace.exact else 'float'})")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_fig4(points: Sequence[Any], path: str | Path) -> Path:
    """Throughput [veh/h] against the IV share [%] (Fig. 4)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot([100 * p.share for p in points], [p.throughput for p in points], "o-")
    ax.set_xlabel("IV share [%]")
    ax.set_ylabel("throughput [veh/h] (3600 v / mean spacing)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

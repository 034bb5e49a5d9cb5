"""A PNG of a counterexample's trace: positions, speeds and gaps over time (matplotlib, Agg)."""

from __future__ import annotations

import io
from typing import Any

import numpy as np

from ..sim.api import Trace


def _floats(a: Any) -> np.ndarray:
    return np.array([[np.nan if x is None else float(x) for x in row] for row in a], dtype=float)


def plot_trace(trace: Trace, *, title: str = "") -> bytes:
    """PNG bytes of *trace* (times [s] against positions [m], speeds [m/s], gaps and margins [m])."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    times = np.array([float(t) for t in trace.times])
    x, v = _floats(trace.x), _floats(trace.v)
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    n = x.shape[1]
    for i in range(n):
        cls = trace.scenario.vehicles[i].cls if i < len(trace.scenario.vehicles) else "?"
        axes[0].plot(times, x[:, i], label=f"{i} ({cls})")
        axes[1].plot(times, v[:, i])
    order = np.argsort(-x, axis=1)
    xs = np.take_along_axis(x, order, axis=1)
    for j in range(n - 1):
        axes[2].plot(times, xs[:, j] - xs[:, j + 1], label=f"gap {j + 1}")
    if trace.margin is not None:
        m = _floats(trace.margin)
        for i in range(n):
            if np.isfinite(m[:, i]).any():
                axes[2].plot(times, m[:, i], linestyle="--", label=f"margin {i}")
    for viol in trace.violations[:5]:
        step = min(int(viol.step), len(times) - 1)
        for ax in axes:
            ax.axvline(times[step], color="red", linewidth=0.8, alpha=0.6)
    axes[0].set_ylabel("position x [m]")
    axes[1].set_ylabel("speed v [m/s]")
    axes[2].set_ylabel("gap / margin [m]")
    axes[2].set_xlabel("time [s]")
    axes[2].axhline(0, color="black", linewidth=0.6)
    axes[0].legend(fontsize=7, loc="best")
    axes[2].legend(fontsize=7, loc="best")
    fig.suptitle(title or trace.scenario.name, fontsize=9)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    return buf.getvalue()

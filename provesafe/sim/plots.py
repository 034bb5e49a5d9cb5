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


FSM_COLOURS = {"free": "tab:green", "wait": "tab:orange", "processing": "tab:red"}


def fig5_snapshot_steps(trace: Trace, count: int = 6) -> list[int]:
    """*count* steps evenly spaced over the run (first and last included)."""
    last = len(trace.times) - 1
    return sorted({round(k * last / (count - 1)) for k in range(count)})


def plot_fig5(trace: Trace, path: str | Path, steps: Sequence[int] | None = None) -> Path:
    """Snapshots like Fig. 5 (a)-(f): three lanes (1, 0, -1 from top), HVs as triangles, IVs as squares,
    coloured by FSM state (free green, wait orange, processing red); x [m] along the road."""
    plt = _plt()
    steps = list(steps) if steps is not None else fig5_snapshot_steps(trace)
    x = np.asarray(trace.x, dtype=float)
    y = np.asarray(trace.y, dtype=float)
    W = float(y.max() - y.min()) / 2 if y.max() > y.min() else 3.7
    fig, axes = plt.subplots(len(steps), 1, figsize=(9, 1.35 * len(steps) + 0.6), sharey=True)
    axes = np.atleast_1d(axes)
    for ax, s, letter in zip(axes, steps, "abcdefghijkl", strict=False):
        lo, hi = x[s].min() - 10, x[s].max() + 10
        for edge in (-1.5, -0.5, 0.5, 1.5):
            ax.axhline(edge * W, color="0.6", lw=0.8, ls="-" if abs(edge) == 1.5 else "--")
        for i, spec in enumerate(trace.scenario.vehicles):
            state = str(trace.fsm[s][i]) if trace.fsm is not None else "free"
            ax.plot(x[s, i], y[s, i], "^" if spec.cls == "hv" else "s", ms=9, color=FSM_COLOURS.get(state, "k"),
                    mec="k")
            ax.annotate(str(i), (x[s, i], y[s, i]), textcoords="offset points", xytext=(6, 4), fontsize=7)
        ax.set_xlim(lo, hi)
        ax.set_ylim(-1.5 * W, 1.5 * W)
        ax.set_yticks([W, 0, -W], ["1", "0", "-1"])
        ax.set_ylabel(f"({letter})", rotation=0, labelpad=14)
        ax.text(0.995, 0.9, f"t = {float(trace.times[s]):.2f} s", transform=ax.transAxes, ha="right", va="top",
                fontsize=8)
    axes[-1].set_xlabel("x [m]")
    fig.suptitle(f"{trace.scenario.name}: triangles HVs, squares IVs; green free, orange wait, red processing",
                 fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_lane_strip(trace: Trace, path: str | Path) -> Path:
    """Lane position against x over the run: each vehicle's path (y [m] vs x [m]), solid while free, thick
    while processing, dotted while waiting; time runs left to right with the positions."""
    plt = _plt()
    x = np.asarray(trace.x, dtype=float)
    y = np.asarray(trace.y, dtype=float)
    fig, ax = plt.subplots(figsize=(10, 3.2))
    for i, spec in enumerate(trace.scenario.vehicles):
        line = ax.plot(x[:, i], y[:, i], "-", lw=1, label=f"{i} {spec.cls}")[0]
        fsm = np.asarray(trace.fsm[:, i], dtype=str) if trace.fsm is not None else np.array(["free"] * len(x))
        for state, style in (("processing", dict(lw=3.5, ls="-")), ("wait", dict(lw=1.5, ls=":"))):
            mask = fsm == state
            if mask.any():
                ax.plot(np.where(mask, x[:, i], np.nan), np.where(mask, y[:, i], np.nan), color=line.get_color(),
                        **style)  # type: ignore[arg-type]
        every = max(1, len(x) // 10)
        ax.plot(x[::every, i], y[::every, i], "^" if spec.cls == "hv" else "s", ms=4, color=line.get_color())
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m] (lanes 1, 0, -1)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=6, loc="upper left")
    ax.set_title(f"{trace.scenario.name}: lane vs x (markers every {len(x) // 10 * float(trace.times[1]):.1f} s; "
                 "thick = processing, dotted = wait)", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

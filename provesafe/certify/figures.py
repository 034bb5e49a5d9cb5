"""Figures of a certification: verdict and margin heatmaps per parameter set, a grid summary.

``heatmaps(cert, out_dir)``: for each braking-feasible problem of a certificate, the cells over
(follower speed v, leader speed vL) at the boundary gap gap = D(v, vL), coloured by verdict, and
by the lower bound of the margin [m] the engine proved on each cell. ``grid_summary(results,
path)``: per parameter set, the certified / refuted / unknown volume fractions of every claim.
matplotlib with the Agg backend (no display needed).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from fractions import Fraction
from pathlib import Path
from typing import Any

from ..safeio import replace_atomic

COLOURS = {"certified": "#2e7d32", "refuted": "#c62828", "unknown": "#f9a825", "vacuous": "#bdbdbd"}


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _rect(bounds: Sequence[Sequence[str]]) -> tuple[float, float, float, float]:
    (a, b), (c, d) = ([float(Fraction(x)) for x in pair] for pair in bounds[:2])
    return a, c, b - a, d - c


def heatmaps(cert: Mapping[str, Any], out_dir: str | Path, *, claim: str = "braking-feasible",
             limit: int = 8) -> list[Path]:
    """Write one PNG per parameter set: verdict and margin lower-bound maps of *claim*'s problems."""
    plt = _plt()
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Rectangle

    problems = [p for p in cert["problems"] if p["claim"] == claim and p["names"][:2] == ["v", "vL"]][:limit]
    if not problems:
        return []
    fig, axes = plt.subplots(len(problems), 2, figsize=(10, 4.2 * len(problems)), squeeze=False)
    for row, p in enumerate(problems):
        rects = [Rectangle(_rect(c["bounds"])[:2], *_rect(c["bounds"])[2:]) for c in p["cells"]]
        ax = axes[row][0]
        ax.add_collection(PatchCollection(rects, facecolors=[COLOURS[c["status"]] for c in p["cells"]],
                                          edgecolors="none"))
        ax.set_title(f"{p['rule_key']}: verdict per cell\n{_reading(p)}", fontsize=8)
        ax2 = axes[row][1]
        lows = [max(float(Fraction(c["lower"])), -0.05) if c.get("lower") is not None else -0.05 for c in p["cells"]]
        coll = PatchCollection([Rectangle(_rect(c["bounds"])[:2], *_rect(c["bounds"])[2:]) for c in p["cells"]],
                               cmap="viridis", edgecolors="none")
        coll.set_array(lows)
        ax2.add_collection(coll)
        fig.colorbar(coll, ax=ax2, label="proved lower bound of the worst margin [m] (clipped at -0.05)")
        ax2.set_title(f"{p['rule_key']}: margin lower bound at gap = D(v, vL)", fontsize=8)
        for a in (ax, ax2):
            (x0, x1), (y0, y1) = ([float(Fraction(x)) for x in b] for b in p["box"][:2])
            a.set_xlim(x0, x1)
            a.set_ylim(y0, y1)
            a.set_xlabel("follower speed v [m/s]")
            a.set_ylabel("leader speed vL [m/s]")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{cert['params'].get('name', 'params')}-{claim}.png"
    fig.tight_layout()
    with replace_atomic(path) as tmp:  # readers never see half a figure
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return [path]


def _reading(p: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in sorted(p.get("interpretation", {}).items()))


def grid_summary(results: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """Stacked bars: per parameter set and claim, the certified / refuted / unknown volume (mean over
    the obligations of the claim)."""
    plt = _plt()
    claims = sorted({o["claim"] for r in results for o in r["obligations"]})
    names = [r["params"]["name"] for r in results]
    fig, axes = plt.subplots(1, max(1, len(claims)), figsize=(4 + 2 * len(names), 4), squeeze=False)
    for ax, claim in zip(axes[0], claims, strict=False):
        bottoms = [0.0] * len(names)
        for status in ("certified", "refuted", "unknown", "vacuous"):
            vals = []
            for r in results:
                obs = [o for o in r["obligations"] if o["claim"] == claim]
                vals.append(sum(o["evidence"]["volume_fraction"][status] for o in obs) / max(1, len(obs)))
            ax.bar(names, vals, bottom=bottoms, color=COLOURS[status], label=status)
            bottoms = [b + v for b, v in zip(bottoms, vals, strict=True)]
        ax.set_title(claim, fontsize=9)
        ax.set_ylabel("mean volume fraction of the box")
        ax.tick_params(axis="x", rotation=60, labelsize=7)
    axes[0][0].legend(fontsize=7)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    with replace_atomic(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path

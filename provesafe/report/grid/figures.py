"""Maps of a grid report over its varied parameters: per physical property, each set a square coloured by the
property's status there (index.status_of), with the exact boundaries of the symbolic verdicts (``boundary``) of
that property's obligations drawn where one involves the plotted parameters.

Drawn for grids that vary one or two parameters (d_min x h when both vary); a grid varying more has no map (the
index says so). The plotted values are the sets' exact values converted to floats for the picture; the boundary
curve is the cells' exact conditions evaluated on a mesh (a drawing: the verdicts are the table's).
"""

from __future__ import annotations

import itertools
import json
from fractions import Fraction
from pathlib import Path
from typing import Any

from ..properties import PROPERTIES, TITLES, property_of
from .boundary import AXIS_SYMBOL, exact_status, load_partitions, reading_key, status_field
from .plan import GridPlan

COLOURS = {"holds": "#2e7d32", "refuted": "#c62828", "unknown": "#f9a825", "not checked": "#ffffff"}
LINES = ("k-", "b--", "m-.", "c:", "k--", "b:")
MAX_CURVES = len(LINES)
PREFERRED = ("d_min", "h")


def plot_axes(plan: GridPlan) -> tuple[str, str | None] | None:
    """(x key, y key or None) of the maps, or None when the grid varies more than two parameters."""
    keys = [a.key for a in plan.axes]
    if not keys or len(keys) > 2:
        return None
    if set(PREFERRED) <= set(keys):
        return PREFERRED
    return (keys[0], keys[1] if len(keys) == 2 else None)


def _value(text: str) -> Fraction:
    return Fraction(text)


def boundaries_for(plan: GridPlan, docs: list[dict[str, Any]], prop: str, axes: tuple[str, str | None],
                   partitions: dict[tuple[str, str], Any]) -> list[dict[str, Any]]:
    """The symbolic verdicts of *prop*'s obligations (as the sets' rows name them) whose cells involve a plotted
    parameter: their cells, and whether each set's own verdict agrees with the exact cell status there."""
    x, y = axes
    plotted = {AXIS_SYMBOL.get(x)} | ({AXIS_SYMBOL.get(y)} if y else set())
    found: dict[tuple[str, str], dict[str, Any]] = {}
    for i, doc in enumerate(docs):
        for r in doc["verdicts"]:
            rid = str(r.get("id"))
            p = property_of(rid)
            if not p or p[0] != prop or r.get("engine") != "prove":
                continue
            part = partitions.get((rid, reading_key(dict(r.get("interpretation") or {}))))
            if part is None or not (part.symbols() & plotted):
                continue
            cells = [{"status": c.status, "conditions": c.text, "horizon": c.horizon} for c in part.cells]
            key = (rid, json.dumps([part.outcome, part.statement, cells], sort_keys=True))
            entry = found.setdefault(key, {"id": rid, "readings": [], "outcome": part.outcome,
                                           "statement": part.statement, "cells": cells, "agree": [],
                                           "disagree": [], "no_prediction": [], "drawn": False,
                                           "same_curve_as": None, "_part": part})
            if part.interpretation not in entry["readings"]:
                entry["readings"].append(part.interpretation)
            predicted = exact_status(part, plan.sets[i])
            name = f"{plan.sets[i].name} [{_reading(part.interpretation)}]"
            if predicted in ("proved", "refuted"):
                ok = (predicted == "proved") == (r.get("verdict") in ("proved", "certified"))
                entry["agree" if ok else "disagree"].append(name)
            else:
                entry["no_prediction"].append(name)
    out = [found[k] for k in sorted(found)]
    for e in out:
        e["readings"].sort(key=lambda d: json.dumps(d, sort_keys=True))
    return out


def _reading(interp: dict[str, str]) -> str:
    return ", ".join(f"{k}={v}" for k, v in sorted(interp.items())) or "no ambiguity"


def draw_maps(plan: GridPlan, rows: list[dict[str, Any]], docs: list[dict[str, Any]],
              folder: Path) -> list[dict[str, Any]]:
    """Write ``folder/maps.png`` (one panel per property) and return the index entries per property (no times,
    no floats beyond the drawing)."""
    axes = plot_axes(plan)
    if axes is None:
        why = ("the grid varies no parameter" if not plan.axes else
               f"the grid varies {len(plan.axes)} parameters ({', '.join(a.key for a in plan.axes)}); maps are "
               "drawn for one or two")
        return [{"property": p, "figure": None, "note": why, "boundaries": [], "curves": []} for p in PROPERTIES]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    partitions, note = load_partitions(plan.protocol)
    x, y = axes
    symbolic = bool(partitions) and x in AXIS_SYMBOL and (y is None or y in AXIS_SYMBOL)
    if partitions and not symbolic:
        note = "no parameter of the symbolic run is plotted, so no boundary is drawn"
    xv = [float(_value(v)) for v in _axis(plan, x)]
    yv = [float(_value(v)) for v in _axis(plan, y)] if y else [0.0] * len(plan.sets)
    folder.mkdir(parents=True, exist_ok=True)
    fig, grid = plt.subplots(2, 3, figsize=(11, 6.4) if y else (11, 3.6), squeeze=False)
    panels = list(grid.flat)
    out = []
    for prop, ax in zip(PROPERTIES, panels, strict=False):
        bounds = boundaries_for(plan, docs, prop, axes, partitions) if symbolic else []
        _squares(ax, xv, yv, [r["properties"][prop] for r in rows])
        drawn = _curves(ax, plan, bounds, xv, yv, x, y)
        if drawn:
            ax.legend(handles=[Line2D([], [], color=d["style"][0], linestyle=_ls(d["style"]), label=_clip(d["label"]))
                               for d in drawn], fontsize=6, loc="upper right")
        ax.set_xlabel(_label(x), fontsize=8)
        if y:
            ax.set_ylabel(_label(y), fontsize=8)
        else:
            ax.set_yticks([])
        ax.tick_params(labelsize=7)
        ax.set_title(TITLES[prop], fontsize=8)
        for b in bounds:
            b.pop("_part", None)
        out.append({"property": prop, "figure": "figures/maps.png", "x": x, "y": y, "note": note,
                    "boundaries": bounds, "curves": [d["label"] for d in drawn]})
    key = panels[len(PROPERTIES)]
    key.axis("off")
    key.legend(handles=[Patch(facecolor=c, edgecolor="#555555", label=s) for s, c in COLOURS.items()],
               loc="center", fontsize=8, title="property on the set (every reading)", title_fontsize=8)
    fig.suptitle(f"{plan.protocol.id}, grid {plan.name}: lines = exact boundaries of prove --symbolic", fontsize=9)
    fig.tight_layout()
    fig.savefig(folder / "maps.png", dpi=80, metadata={"Software": None})
    plt.close(fig)
    return out


def _curves(ax: Any, plan: GridPlan, bounds: list[dict[str, Any]], xv: list[float], yv: list[float], x: str,
            y: str | None) -> list[dict[str, str]]:
    """Draw the distinct boundaries of *bounds* (at most ``MAX_CURVES``); mark each entry drawn or not."""
    import numpy as np

    if not bounds:
        return []
    xs, ys = _mesh(xv, yv, x, y)
    seen: dict[bytes, int] = {}
    drawn: list[dict[str, str]] = []
    for b in bounds:
        field = status_field(b["_part"], plan.sets[0], xs, ys, AXIS_SYMBOL[x], AXIS_SYMBOL.get(y) if y else None)
        if field is None or not np.isfinite(field).any() or np.nanmin(field) == np.nanmax(field):
            continue  # a symbol not bound, or no boundary inside the plotted range
        sig = np.nan_to_num(field, nan=9.0).tobytes()
        if sig in seen:
            b["drawn"], b["same_curve_as"] = True, drawn[seen[sig]]["label"]
            continue
        if len(drawn) >= MAX_CURVES:
            continue
        style = LINES[len(drawn)]
        ax.contour(xs, ys, np.nan_to_num(field, nan=0.0), levels=[-0.5, 0.5], colors=style[0],
                   linestyles=_ls(style), linewidths=1.2)
        n = len(b["readings"])
        label = f"{b['id']} [{_reading(b['readings'][0])}]" if n == 1 else f"{b['id']} ({n} readings)"
        seen[sig] = len(drawn)
        drawn.append({"label": label, "style": style})
        b["drawn"] = True
    return drawn


def _axis(plan: GridPlan, key: str | None) -> tuple[str, ...]:
    for a in plan.axes:
        if a.key == key:
            return a.values
    raise KeyError(key)


def _ls(style: str) -> Any:
    return {"-": "solid", "--": "dashed", "-.": "dashdot", ":": "dotted"}[style[1:]]


def _clip(text: str, n: int = 70) -> str:
    return text if len(text) <= n else text[: n - 3] + "..."


def _label(key: str) -> str:
    units = {"h": "s", "d_min": "m", "lane_width": "m", "vehicle_length": "m", "horizon": "slots"}
    unit = units.get(key, "m/s^2" if key.endswith(("a_min", "a_max")) else "m/s" if key.endswith("v_max") else "")
    return f"{key} [{unit}]" if unit else key


def _mesh(xv: list[float], yv: list[float], x: str, y: str | None) -> tuple[Any, Any]:
    import numpy as np

    from ...params import RANGES

    def span(v: list[float], key: str) -> Any:
        lo, hi = min(v), max(v)
        pad = (hi - lo) * 0.15 or 1.0
        a, b = lo - pad, hi + pad
        bounds = RANGES.get(key.rsplit(".", 1)[-1])
        if bounds is not None:  # the admissible range only (params.RANGES); an open end a step inside
            a, b = max(a, float(bounds[0])), min(b, float(bounds[1]))
            if key == "h" or (bounds[2] and a == float(bounds[0])):
                a += (b - a) / 1000
        return np.linspace(a, b, 241)

    xs = span(xv, x)
    ys = span(yv, y) if y else np.linspace(-0.5, 0.5, 3)
    return np.meshgrid(xs, ys)


def _squares(ax: Any, xv: list[float], yv: list[float], statuses: list[str]) -> None:
    """One square per set at its (x, y), coloured by status; the square size from the spacing of the values."""
    from matplotlib.patches import Rectangle

    def step(v: list[float]) -> float:
        u = sorted(set(v))
        gaps = [b - a for a, b in itertools.pairwise(u)]
        return 0.8 * min(gaps) if gaps else 0.8

    sx, sy = step(xv), step(yv)
    for xi, yi, st in zip(xv, yv, statuses, strict=True):
        ax.add_patch(Rectangle((xi - sx / 2, yi - sy / 2), sx, sy, facecolor=COLOURS[st], edgecolor="#555555",
                               alpha=0.85))
    ax.set_xlim(min(xv) - sx, max(xv) + sx)
    ax.set_ylim(min(yv) - sy, max(yv) + sy)

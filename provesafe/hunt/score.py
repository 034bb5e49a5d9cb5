"""How close a (float) trace came to violating each monitored property: the search's guide.

The score of a property is a signed margin [m], negative or zero when the property is violated:
it is what ``hypothesis.target()`` climbs (its negation). Scores steer the search only; a violation
counts when the simulator's monitors report it and the exact replay confirms it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..claims import safety
from ..interpretations import Interpretation
from ..params import Params
from ..sim.api import Trace

GAP_PROPERTIES = ("collision", "min-gap")
"""Properties whose score is a gap; their climbing margin counts only pairs that closed in."""


def _thresholds(params: Params, interp: Interpretation) -> tuple[float, float]:
    """The collision and min-gap thresholds [m] of the scores: those of ``claims.safety`` (the collision
    predicate per the ``safe`` reading, the min-gap one d_min). A score is a margin gap - threshold; whether
    the threshold itself is unsafe (strictness) is the monitors' business, the scores only steer."""
    return float(safety.collision(interp, params).threshold), float(safety.min_gap(params).threshold)


def _array(a: Any) -> np.ndarray:
    arr = np.asarray(a)
    if arr.dtype == object:
        arr = np.vectorize(lambda x: np.nan if x is None else float(x), otypes=[float])(arr)
    return arr.astype(float)


def pair_gaps(trace: Trace) -> np.ndarray:
    """Gap [m] of every vehicle to the vehicle ahead of it in its lane at step 0, per step
    (shape [steps, vehicles], NaN for front vehicles and for steps where the two are in different lanes)."""
    x = _array(trace.x)
    n = x.shape[1]
    lanes0 = [vs.lane for vs in trace.scenario.vehicles]
    x0 = [vs.x for vs in trace.scenario.vehicles]
    out = np.full_like(x, np.nan)
    lane = None if trace.lane is None else np.asarray(trace.lane)
    for i in range(n):
        ahead = [j for j in range(n) if j != i and lanes0[j] == lanes0[i] and x0[j] > x0[i]]
        if not ahead:
            continue
        j = min(ahead, key=lambda k: x0[k])
        gap = x[:, j] - x[:, i]
        if lane is not None and lane.shape == x.shape:
            gap = np.where(lane[:, i] == lane[:, j], gap, np.nan)
        out[:, i] = gap
    return out


def _nanmin(a: np.ndarray) -> float:
    finite = a[np.isfinite(a)]
    return float(finite.min()) if finite.size else math.inf


def property_scores(trace: Trace, params: Params, interp: Interpretation) -> dict[str, float]:
    """Signed margin [m] per property (smaller is closer to a violation; <= 0 when violated)."""
    gaps = pair_gaps(trace)
    threshold, gap_min = _thresholds(params, interp)
    scores = {"collision": _nanmin(gaps) - threshold, "min-gap": _nanmin(gaps) - gap_min}
    inv: float = math.inf
    iv_m: float = math.inf
    hv_m: float = math.inf
    if trace.margin is not None:
        m = _array(trace.margin)
        inv = _nanmin(m)
        classes = np.array([vs.cls for vs in trace.scenario.vehicles])
        if m.ndim == 2 and m.shape[1] == len(classes):
            iv_m = _nanmin(m[:, classes == "iv"]) if (classes == "iv").any() else math.inf
            hv_m = _nanmin(m[:, classes == "hv"]) if (classes == "hv").any() else math.inf
    scores["invariant"] = inv
    scores["mpc-infeasible"] = iv_m
    scores["hv-rule"] = hv_m
    scores["lane-change"] = math.inf
    worst = trace.meta.get("min_margin") if isinstance(trace.meta, dict) else None
    if isinstance(worst, dict):  # the simulator's own monitors (smallest margin per property)
        for prop, rec in worst.items():
            try:
                scores[prop] = float(rec["margin"])
            except (KeyError, TypeError, ValueError):
                continue
    for viol in trace.violations:
        try:
            vm = float(viol.margin)
        except (TypeError, ValueError):
            vm = 0.0
        if not math.isfinite(vm):
            vm = 0.0
        prev: float = scores.get(viol.property, math.inf)
        scores[viol.property] = min(prev, vm, 0.0)
    return scores


def _relative_loss(gaps: np.ndarray, threshold: float) -> float:
    """min over pairs and steps of (gap_t - threshold) / (gap_0 - threshold): 1 when no gap ever shrinks,
    <= 0 when some gap reaches the threshold (pairs already at or below it at step 0 are skipped)."""
    if gaps.shape[0] == 0:
        return math.inf
    g0 = gaps[0] - threshold
    ok = np.isfinite(g0) & (g0 > 0)
    if not ok.any():
        return math.inf
    rel = (gaps[:, ok] - threshold) / g0[ok]
    return _nanmin(rel)


def guides(trace: Trace, params: Params, interp: Interpretation) -> dict[str, float]:
    """Search guides per property, larger is closer to a violation (what ``hypothesis.target`` maximises).

    collision / min-gap: the fraction of the initial gap (above the threshold) lost at worst, so that
    a scenario whose gap starts small is not mistaken for progress; the others: minus the score [m].
    """
    scores = property_scores(trace, params, interp)
    gaps = pair_gaps(trace)
    out = {k: -v for k, v in scores.items() if math.isfinite(v)}
    for prop, thr in zip(GAP_PROPERTIES, _thresholds(params, interp), strict=True):
        rel = _relative_loss(gaps, thr)
        if math.isfinite(rel):
            out[prop] = 1.0 - rel
        if violated(trace, prop):
            out[prop] = max(out.get(prop, 1.0), 1.0) + 1.0
    return out


def _closing(smallest: list[tuple[float, float]], threshold: float) -> float:
    """min over pairs whose gap fell below its start of (smallest gap - threshold) [m]; +inf if none fell."""
    closed = [g_min - threshold for g_min, g0 in smallest if math.isfinite(g_min) and g_min < g0]
    return min(closed) if closed else math.inf


def climb_margins(trace: Trace, params: Params, interp: Interpretation) -> dict[str, float]:
    """What the margin climb (``climb``) minimises per property [m]: the score, except for collision and
    min-gap, where only pairs whose gap fell below its initial value count (a pair that starts close and
    opens is no progress towards a collision; without this the climb is drawn to tiny initial gaps)."""
    out = property_scores(trace, params, interp)
    gaps = pair_gaps(trace)
    pairs = []
    for i in range(gaps.shape[1]):
        col = gaps[:, i]
        finite = col[np.isfinite(col)]
        if finite.size and np.isfinite(col[0]):
            pairs.append((float(finite.min()), float(col[0])))
    for prop, thr in zip(GAP_PROPERTIES, _thresholds(params, interp), strict=True):
        out[prop] = min(out[prop], 0.0) if violated(trace, prop) else _closing(pairs, thr)
    return out


def violated(trace: Trace, prop: str) -> bool:
    """The simulator's monitors report a violation of *prop* in *trace*."""
    return any(v.property == prop for v in trace.violations)


# --- the same scores from a batch outcome (``provesafe.sim.batch``), without a trace -------------------
def batch_scores(outcome: Any, params: Params, interp: Interpretation) -> dict[str, float]:
    """``property_scores`` of a ``sim.batch.BatchOutcome`` (the batch path keeps no trace; it keeps the
    minima the scores are made of: per-pair smallest gap, per-class smallest invariant margin, the
    monitors' smallest margin per property and the violated properties)."""
    threshold, gap_min = _thresholds(params, interp)
    gaps = [g for g in outcome.min_gap if g is not None and math.isfinite(g)]
    smallest = min(gaps) if gaps else math.inf
    iv_m, hv_m = outcome.class_margin.get("iv", math.inf), outcome.class_margin.get("hv", math.inf)
    scores = {"collision": smallest - threshold, "min-gap": smallest - gap_min,
              "invariant": min(iv_m, hv_m), "mpc-infeasible": iv_m, "hv-rule": hv_m, "lane-change": math.inf}
    for prop, rec in outcome.min_margin.items():
        scores[prop] = float(rec.margin)
    for prop in outcome.first:
        scores[prop] = min(scores.get(prop, math.inf), 0.0)
    return scores


def batch_guides(outcome: Any, params: Params, interp: Interpretation) -> dict[str, float]:
    """``guides`` of a ``sim.batch.BatchOutcome`` (see ``batch_scores``)."""
    scores = batch_scores(outcome, params, interp)
    out = {k: -v for k, v in scores.items() if math.isfinite(v)}
    for prop, thr in zip(GAP_PROPERTIES, _thresholds(params, interp), strict=True):
        rel = math.inf
        for g_min, g0 in zip(outcome.min_gap, outcome.gap0, strict=True):
            if g_min is None or g0 is None or not math.isfinite(g0) or not g0 - thr > 0:
                continue
            rel = min(rel, (g_min - thr) / (g0 - thr))
        if math.isfinite(rel):
            out[prop] = 1.0 - rel
        if outcome.violated(prop):
            out[prop] = max(out.get(prop, 1.0), 1.0) + 1.0
    return out


def batch_climb_margins(outcome: Any, params: Params, interp: Interpretation) -> dict[str, float]:
    """``climb_margins`` of a ``sim.batch.BatchOutcome`` (per pair: its smallest and initial gap)."""
    out = batch_scores(outcome, params, interp)
    pairs = [(g_min, g0) for g_min, g0 in zip(outcome.min_gap, outcome.gap0, strict=True)
             if g_min is not None and g0 is not None and math.isfinite(g0)]
    for prop, thr in zip(GAP_PROPERTIES, _thresholds(params, interp), strict=True):
        out[prop] = min(out[prop], 0.0) if outcome.violated(prop) else _closing(pairs, thr)
    return out

"""Trace files: one ``.npz`` holding the arrays and a JSON header (scenario, violations, meta).

Exact traces store every number as ``"p/q"`` text so that nothing is rounded; float arrays are
stored as float64. ``load_trace`` rebuilds an equal ``Trace``.
"""

from __future__ import annotations

import io
import json
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from ..ball import Ball
from ..params import fstr
from ..verdict import write_atomic
from .api import Scenario, Segment, Trace, VehicleSpec, Violation

ARRAYS = ("times", "x", "v", "y", "theta", "lane", "fsm", "distance", "margin", "status")
SCHEMA = "provesafe.trace/1"


def _num(x: Any) -> Any:
    if isinstance(x, Fraction):
        return fstr(x)
    if isinstance(x, Ball):
        return x.text()  # "lower..upper": an enclosure of the exact replay
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    return x


def scenario_to_dict(s: Scenario) -> dict[str, Any]:
    """A JSON-ready scenario (exact values as "p/q")."""
    return {
        "name": s.name, "steps": s.steps, "iv_choice": s.iv_choice, "objective": s.objective,
        "platoon_spacing": None if s.platoon_spacing is None else fstr(s.platoon_spacing),
        "desired_speed": None if s.desired_speed is None else fstr(s.desired_speed),
        "vehicles": [{"cls": v.cls, "x": fstr(v.x), "v": fstr(v.v), "lane": v.lane, "target_lane": v.target_lane,
                      "request_at": v.request_at, "platoon": v.platoon} for v in s.vehicles],
        "leader": {str(k): [[fstr(g.accel), g.slots] for g in segs] for k, segs in s.leader.items()},
        "hv_actions": {str(k): [[fstr(g.accel), g.slots] for g in segs] for k, segs in s.hv_actions.items()},
    }


def scenario_from_dict(d: dict[str, Any]) -> Scenario:
    def segs(table: dict[str, Any]) -> dict[int, tuple[Segment, ...]]:
        return {int(k): tuple(Segment(Fraction(a), int(n)) for a, n in v) for k, v in table.items()}

    return Scenario(
        d["name"], tuple(VehicleSpec(v["cls"], Fraction(v["x"]), Fraction(v["v"]), v["lane"], v["target_lane"],
                                     v["request_at"], v["platoon"]) for v in d["vehicles"]),
        int(d["steps"]), segs(d["leader"]), segs(d["hv_actions"]), d["iv_choice"], d["objective"],
        None if d["platoon_spacing"] is None else Fraction(d["platoon_spacing"]),
        None if d["desired_speed"] is None else Fraction(d["desired_speed"]))


def save_trace(trace: Trace, path: str | Path) -> Path:
    """Write *trace* to ``path`` (``.npz``), atomically."""
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_suffix(".npz")
    arrays: dict[str, Any] = {}
    for name in ARRAYS:
        a = getattr(trace, name)
        if a is None:
            continue
        a = np.asarray(a)
        if a.dtype == object:
            a = np.vectorize(lambda z: "" if z is None else str(_num(z)), otypes=[str])(a) if a.size else \
                a.astype(str)
            arrays[name + "__text"] = a
        else:
            arrays[name] = a
    header = {"schema": SCHEMA, "scenario": scenario_to_dict(trace.scenario), "exact": trace.exact,
              "violations": [{"property": v.property, "step": v.step, "vehicle": v.vehicle,
                              "margin": str(_num(v.margin)), "detail": v.detail} for v in trace.violations],
              "meta": json.loads(json.dumps(trace.meta, default=lambda o: str(_num(o))))}
    arrays["header"] = np.array(json.dumps(header))
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    write_atomic(path, buf.getvalue())
    return path


def _parse(text: str, exact: bool, name: str) -> Any:
    if name in ("status", "fsm"):
        return text
    if text == "":
        return None
    if exact and ".." in text:
        return Ball.parse(text)
    if exact and text in ("nan", "inf", "-inf"):
        return float(text)  # "no value" markers (e.g. the margin of a vehicle with no leader)
    return Fraction(text) if exact else float(text)


def load_trace(path: str | Path) -> Trace:
    """Read a trace written by ``save_trace``."""
    with np.load(Path(path), allow_pickle=False) as data:
        header = json.loads(str(data["header"]))
        exact = bool(header["exact"])
        fields: dict[str, Any] = {}
        for name in ARRAYS:
            if name in data:
                fields[name] = data[name]
            elif name + "__text" in data:
                txt = data[name + "__text"]
                fields[name] = np.array([_parse(str(t), exact, name) for t in txt.reshape(-1)],
                                        dtype=object).reshape(txt.shape)
    viol = [Violation(v["property"], v["step"], v["vehicle"],
                      _parse(v["margin"], exact, "margin"), v["detail"])
            for v in header["violations"]]
    return Trace(scenario=scenario_from_dict(header["scenario"]), violations=viol, exact=exact,
                 meta=header["meta"], **fields)

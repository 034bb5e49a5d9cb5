"""Scenarios, params and exact numbers as JSON, and back, with the schema checked on the way in.

A counterexample file is user input: every field is validated and a problem is reported as an
``InvalidCounterexample`` naming the field (``scenario.vehicles[1].v``) and the value. Exact values
are written as ``"p/q"`` strings (``"-8"``, ``"1/100"``); nothing is ever evaluated.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from fractions import Fraction
from typing import Any

from ..errors import InvalidCounterexample, ProvesafeError
from ..params import Params, fstr, params_from_mapping
from ..sim.api import Scenario, Segment, VehicleSpec

_FRACTION = re.compile(r"^\s*-?\d{1,40}(/\d{1,40})?\s*$")
CLASSES = ("iv", "hv")
LANES = (1, 0, -1)
IV_CHOICES = ("brake", "max-feasible", "min-feasible", "optimal")
OBJECTIVES = ("follow", "join", "maintain", "split")
MAX_VEHICLES = 64
MAX_STEPS = 100_000
MAX_SEGMENTS = 1_000


class Source:
    """Where a value comes from (the file), for error messages."""

    def __init__(self, path: str | None) -> None:
        self.path = path

    def fail(self, field: str, message: str, value: Any = None, hint: str | None = None) -> InvalidCounterexample:
        return InvalidCounterexample(message, source=self.path, field=field, value=value,
                                     hint=hint or "See docs/formats.md#counterexample.")


def exact_text(x: Fraction | int) -> str:
    """An exact value as ``"p/q"`` text (``"3"``, ``"-1/100"``)."""
    return fstr(Fraction(x))


def parse_exact(value: Any, field: str, src: Source) -> Fraction:
    """A ``"p/q"`` string (or an int) as a Fraction; floats are refused (they are not exact)."""
    if isinstance(value, bool):
        raise src.fail(field, "must be an exact number as \"p/q\" text, not a boolean", value)
    if isinstance(value, int):
        return Fraction(value)
    if isinstance(value, str) and _FRACTION.match(value):
        num, _, den = value.strip().partition("/")
        if den and int(den) == 0:
            raise src.fail(field, "has a zero denominator", value)
        return Fraction(int(num), int(den) if den else 1)
    raise src.fail(field, "must be an exact number as \"p/q\" text (e.g. \"-8\", \"1/100\")", value)


def _int(value: Any, field: str, src: Source, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise src.fail(field, "must be a whole number", value)
    if not lo <= value <= hi:
        raise src.fail(field, f"must be from {lo} to {hi}", value)
    return value


def _table(value: Any, field: str, src: Source) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise src.fail(field, "must be a JSON object", None if value is None else type(value).__name__)
    return value


def _keys(table: Mapping[str, Any], required: tuple[str, ...], optional: tuple[str, ...], prefix: str,
          src: Source) -> None:
    from ..errors import did_you_mean

    for key in required:
        if key not in table:
            raise src.fail(f"{prefix}{key}", "is required but missing")
    valid = required + optional
    for key in table:
        if key not in valid:
            raise src.fail(f"{prefix}{key}", "is not a known key", hint=did_you_mean(str(key), list(valid)))


# -- segments ------------------------------------------------------------------------------------
def segments_to_json(segments: tuple[Segment, ...]) -> list[dict[str, Any]]:
    return [{"accel": exact_text(s.accel), "slots": s.slots} for s in segments]


def segments_from_json(value: Any, field: str, src: Source) -> tuple[Segment, ...]:
    if not isinstance(value, list):
        raise src.fail(field, "must be a list of {\"accel\": \"p/q\", \"slots\": n} segments")
    if len(value) > MAX_SEGMENTS:
        raise src.fail(field, f"has more than {MAX_SEGMENTS} segments", len(value))
    out = []
    for i, item in enumerate(value):
        f = f"{field}[{i}]"
        t = _table(item, f, src)
        _keys(t, ("accel", "slots"), (), f"{f}.", src)
        out.append(Segment(parse_exact(t["accel"], f"{f}.accel", src), _int(t["slots"], f"{f}.slots", src, 1,
                                                                              MAX_STEPS)))
    return tuple(out)


def _index_map(value: Any, field: str, src: Source, valid: tuple[int, ...]) -> dict[int, tuple[Segment, ...]]:
    t = _table(value, field, src)
    out: dict[int, tuple[Segment, ...]] = {}
    for key, segs in t.items():
        try:
            k = int(key)
        except ValueError:
            raise src.fail(f"{field}.{key}", "must be keyed by a whole number") from None
        if k not in valid:
            raise src.fail(f"{field}.{key}", f"is not one of {', '.join(map(str, valid))}")
        out[k] = segments_from_json(segs, f"{field}.{key}", src)
    return out


# -- vehicles and scenarios ----------------------------------------------------------------------
def vehicle_to_json(vs: VehicleSpec) -> dict[str, Any]:
    d: dict[str, Any] = {"cls": vs.cls, "x": exact_text(vs.x), "v": exact_text(vs.v), "lane": vs.lane}
    if vs.target_lane is not None:
        d["target_lane"] = vs.target_lane
    if vs.request_at is not None:
        d["request_at"] = vs.request_at
    if vs.platoon is not None:
        d["platoon"] = vs.platoon
    return d


def vehicle_from_json(value: Any, field: str, src: Source) -> VehicleSpec:
    t = _table(value, field, src)
    _keys(t, ("cls", "x", "v"), ("lane", "target_lane", "request_at", "platoon"), f"{field}.", src)
    if t["cls"] not in CLASSES:
        raise src.fail(f"{field}.cls", "must be 'iv' or 'hv'", t["cls"])
    v = parse_exact(t["v"], f"{field}.v", src)
    if v < 0:
        raise src.fail(f"{field}.v", "a speed must be >= 0 (m/s)", t["v"])
    lane = t.get("lane", 0)
    if lane not in LANES or isinstance(lane, bool):
        raise src.fail(f"{field}.lane", "must be 1, 0 or -1", lane)
    target = t.get("target_lane")
    if target is not None and (target not in LANES or isinstance(target, bool)):
        raise src.fail(f"{field}.target_lane", "must be 1, 0, -1 or absent", target)
    request = t.get("request_at")
    if request is not None:
        request = _int(request, f"{field}.request_at", src, 0, MAX_STEPS)
    platoon = t.get("platoon")
    if platoon is not None and (not isinstance(platoon, str) or not re.match(r"^[A-Za-z0-9_.\-]{1,32}$", platoon)):
        raise src.fail(f"{field}.platoon", "must be a short name (letters, digits, '_', '-', '.')", platoon)
    return VehicleSpec(t["cls"], parse_exact(t["x"], f"{field}.x", src), v, lane, target, request, platoon)


def scenario_to_json(sc: Scenario) -> dict[str, Any]:
    """A JSON-ready scenario (keys sorted where order does not matter)."""
    d: dict[str, Any] = {
        "name": sc.name,
        "steps": sc.steps,
        "vehicles": [vehicle_to_json(v) for v in sc.vehicles],
        "leader": {str(k): segments_to_json(s) for k, s in sorted(sc.leader.items())},
        "hv_actions": {str(k): segments_to_json(s) for k, s in sorted(sc.hv_actions.items())},
        "iv_choice": sc.iv_choice,
        "objective": sc.objective,
    }
    if sc.platoon_spacing is not None:
        d["platoon_spacing"] = exact_text(sc.platoon_spacing)
    if sc.desired_speed is not None:
        d["desired_speed"] = exact_text(sc.desired_speed)
    return d


def scenario_from_json(value: Any, field: str, src: Source) -> Scenario:
    t = _table(value, field, src)
    _keys(t, ("steps", "vehicles"), ("name", "leader", "hv_actions", "iv_choice", "objective", "platoon_spacing",
                                     "desired_speed"), f"{field}.", src)
    name = t.get("name", "counterexample")
    if not isinstance(name, str) or len(name) > 200:
        raise src.fail(f"{field}.name", "must be text (at most 200 characters)", name)
    steps = _int(t["steps"], f"{field}.steps", src, 1, MAX_STEPS)
    vehicles = t["vehicles"]
    if not isinstance(vehicles, list) or not 1 <= len(vehicles) <= MAX_VEHICLES:
        raise src.fail(f"{field}.vehicles", f"must be a list of 1 to {MAX_VEHICLES} vehicles")
    specs = tuple(vehicle_from_json(v, f"{field}.vehicles[{i}]", src) for i, v in enumerate(vehicles))
    leader = _index_map(t.get("leader", {}), f"{field}.leader", src, LANES)
    hv_actions = _index_map(t.get("hv_actions", {}), f"{field}.hv_actions", src, tuple(range(len(specs))))
    for k in hv_actions:
        if specs[k].cls != "hv":
            raise src.fail(f"{field}.hv_actions.{k}", f"vehicle {k} is an {specs[k].cls.upper()}, not an HV")
    choice = t.get("iv_choice", "optimal")
    if choice not in IV_CHOICES:
        raise src.fail(f"{field}.iv_choice", f"must be one of {', '.join(IV_CHOICES)}", choice)
    objective = t.get("objective", "follow")
    if objective not in OBJECTIVES:
        raise src.fail(f"{field}.objective", f"must be one of {', '.join(OBJECTIVES)}", objective)
    spacing = t.get("platoon_spacing")
    desired = t.get("desired_speed")
    return Scenario(name, specs, steps, leader, hv_actions, choice, objective,
                    None if spacing is None else parse_exact(spacing, f"{field}.platoon_spacing", src),
                    None if desired is None else parse_exact(desired, f"{field}.desired_speed", src))


def params_from_json(value: Any, field: str, src: Source) -> Params:
    """Params from their ``to_dict`` form; a params problem is reported against the counterexample field."""
    t = _table(value, field, src)
    try:
        return params_from_mapping(dict(t), source=None)
    except ProvesafeError as exc:
        sub = f"{field}.{exc.field}" if exc.field else field
        raise src.fail(sub, exc.message, exc.value) from None

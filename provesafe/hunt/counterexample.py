"""Counterexample files: schema, load (validated), save (after an exact re-check), exact replay.

A counterexample is a scenario (Scenario of ``provesafe.sim.api``) plus the params, the protocol
(id and definition hash), the interpretation and the monitored property it violates. It is stored as
``counterexamples/<protocol>/<property>/<short-hash>.json`` with a PNG of the trace beside it. The
short hash is taken over the canonical scenario, params, protocol hash, interpretation and property,
so re-finding the same counterexample rewrites the same file instead of adding a duplicate.

Nothing is written that has not been replayed with ``exact=True`` (Fraction arithmetic) and shown to
violate its property: a float-only violation is not a counterexample. In a multi-lane replay the pose of a
vehicle that changes lanes is not rational (the unicycle of eq. (1)); from its first turning slot on, the
replay carries it as rigorous ball enclosures (``provesafe.ball``), every comparison decided for all points
of the balls. A violation found there has no exact margin but exact rational bounds (``margin_bounds``,
upper bound < 0 or <= 0 as the property needs): it is confirmed by interval arithmetic.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field, replace
from fractions import Fraction
from pathlib import Path
from typing import Any

from .._version import __version__
from ..ball import Ball
from ..errors import InvalidCounterexample
from ..interpretations import Interpretation
from ..params import Params
from ..protocol import Protocol
from ..sim.api import PROPERTIES, Scenario, Trace, Violation
from ..verdict import write_atomic, write_json_atomic
from .codec import (
    Source,
    exact_text,
    params_from_json,
    parse_exact,
    scenario_from_json,
    scenario_to_json,
)

SCHEMA = "provesafe-counterexample/2"
"""Version 2: the short hash covers the recorded violation too (step, vehicle, margin, margin bounds)."""
LEGACY_SCHEMAS = ("provesafe-counterexample/1",)
"""Still read; their hash does not cover the violation (the replay compares it with the recorded one anyway)."""
MAX_FILE_BYTES = 5_000_000
MAX_POSITION = Fraction(10**6)
"""[m] |x| of a vehicle at the start: a road of a thousand kilometres is plenty."""
MAX_REPLAY_WORK = 20_000
"""vehicles x slots of an exact replay: beyond it a file is refused (exact arithmetic would run for hours)."""


@dataclass(frozen=True)
class Found:
    """How a counterexample was found: engine, seed, phase and how much searching it took."""

    engine: str = "hunt"
    seed: int | None = None
    phase: str = "generate"
    examples: int | None = None
    scenario_kind: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"engine": self.engine, "seed": self.seed, "phase": self.phase, "examples": self.examples,
                "scenario_kind": self.scenario_kind}


@dataclass(frozen=True)
class Counterexample:
    """A scenario that violates ``property`` under (protocol, params, interpretation).

    step / vehicle / margin: the first violation of the property in the exact replay (margin [m] as
    an exact Fraction where the simulator gives one); margin_bounds: exact rational bounds [m] of a margin
    known only as an enclosure (interval arithmetic after a lane change has started turning).
    """

    protocol_id: str
    protocol_hash: str
    interpretation: Interpretation
    params: Params
    property: str
    scenario: Scenario
    step: int
    vehicle: int
    margin: Fraction | None
    margin_float: float
    detail: str = ""
    found: Found = field(default_factory=Found)
    protocol_file: str | None = None
    provesafe_version: str = __version__
    margin_bounds: tuple[Fraction, Fraction] | None = None
    schema: str = SCHEMA

    def key(self) -> dict[str, Any]:
        """The canonical identity: what the short hash is taken over (schema 2: the violation included)."""
        out: dict[str, Any] = {"scenario": scenario_to_json(self.scenario), "params": _params_key(self.params),
                               "protocol_hash": self.protocol_hash, "interpretation": self.interpretation.name,
                               "property": self.property}
        if self.schema not in LEGACY_SCHEMAS:
            out["violation"] = self.recorded()
        return out

    def recorded(self) -> dict[str, Any]:
        """The recorded violation: step, vehicle, exact margin (or None) and exact margin bounds (or None)."""
        return {"step": self.step, "vehicle": self.vehicle,
                "margin": None if self.margin is None else exact_text(self.margin),
                "margin_bounds": None if self.margin_bounds is None else [exact_text(b) for b in self.margin_bounds]}

    def short_hash(self) -> str:
        """12 hex digits of sha256 over ``key()`` (canonical JSON)."""
        text = json.dumps(self.key(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    def relative_path(self) -> Path:
        """``<protocol>/<property>/<short-hash>.json``."""
        return Path(self.protocol_id) / self.property / f"{self.short_hash()}.json"

    def to_dict(self, replay: ReplayResult | None = None) -> dict[str, Any]:
        d: dict[str, Any] = {
            "schema": self.schema,
            "provesafe": self.provesafe_version,
            "hash": self.short_hash(),
            "protocol": {"id": self.protocol_id, "hash": self.protocol_hash},
            "interpretation": {"name": self.interpretation.name, "choices": self.interpretation.to_dict()},
            "params": self.params.to_dict(),
            "property": self.property,
            "violation": {"step": self.step, "vehicle": self.vehicle,
                          "margin": None if self.margin is None else exact_text(self.margin),
                          "margin_float": _finite(self.margin_float), "detail": self.detail},
            "scenario": scenario_to_json(self.scenario),
            "found": self.found.to_dict(),
        }
        if self.margin_bounds is not None:
            d["violation"]["margin_bounds"] = [exact_text(b) for b in self.margin_bounds]
            d["violation"]["arithmetic"] = "interval"
        if self.protocol_file is not None:
            d["protocol"]["file"] = self.protocol_file
        if replay is not None:
            d["replay"] = replay.to_dict()
        return d


def _params_key(p: Params) -> dict[str, Any]:
    d = p.to_dict()
    d.pop("name", None)  # the values identify a parameter set, not its name
    return d


def _finite(x: float) -> float | str:
    return x if math.isfinite(x) else str(x)


# -- replay --------------------------------------------------------------------------------------
@dataclass
class ReplayResult:
    """The exact (Fraction) replay of a counterexample.

    reproduces: the property is violated in the exact replay; identical: at the recorded step,
    vehicle and margin; protocol_matches: the protocol definition has the recorded hash.
    """

    property: str
    reproduces: bool
    identical: bool
    step: int | None
    vehicle: int | None
    margin: Fraction | None
    margin_float: float | None
    protocol_matches: bool
    message: str
    violations: list[dict[str, Any]] = field(default_factory=list)
    trace: Trace | None = field(default=None, repr=False)
    source: str | None = None
    margin_bounds: tuple[Fraction, Fraction] | None = None
    recorded: dict[str, Any] | None = None
    """The file's recorded violation (property, step, vehicle, margin, margin_bounds), when replaying a file."""
    mismatch: list[str] = field(default_factory=list)
    """What differs between the recorded and the replayed violation (empty: nothing)."""
    hypotheses: bool = True
    """False when the file's initial state is outside the theorems' hypotheses (then it reproduces nothing)."""

    def replayed(self) -> dict[str, Any]:
        return {"property": self.property if self.reproduces or self.step is not None else None,
                "step": self.step, "vehicle": self.vehicle,
                "margin": None if self.margin is None else exact_text(self.margin),
                "margin_bounds": None if self.margin_bounds is None else [exact_text(b) for b in self.margin_bounds]}

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "exact": True, "reproduces": self.reproduces, "identical": self.identical, "step": self.step,
            "vehicle": self.vehicle, "margin": None if self.margin is None else exact_text(self.margin),
            "margin_float": self.margin_float, "protocol_matches": self.protocol_matches,
            "message": self.message, "violations": self.violations}
        if self.margin_bounds is not None:
            d["margin_bounds"] = [exact_text(b) for b in self.margin_bounds]
            d["arithmetic"] = "interval"
        if self.recorded is not None:
            d["recorded"] = self.recorded
            d["replayed"] = self.replayed()
            d["mismatch"] = self.mismatch
            d["hypotheses"] = self.hypotheses
        return d


def exact_margin(value: Any) -> Fraction | None:
    """A simulator margin as a Fraction when it is exact (Fraction, int, sympy rational), else None."""
    if isinstance(value, Fraction):
        return value
    if isinstance(value, int) and not isinstance(value, bool):
        return Fraction(value)
    try:
        import sympy as sp

        if isinstance(value, sp.Rational):
            return Fraction(int(value.p), int(value.q))
    except ImportError:  # pragma: no cover
        pass
    return None


BOUND_DIGITS = 30
"""Enclosure bounds are rounded outward to this many decimal places (still rigorous bounds, shorter text)."""


def margin_bounds(value: Any) -> tuple[Fraction, Fraction] | None:
    """Exact rational bounds (lower, upper) [m] of a margin known as a ``ball.Ball``, rounded outward to
    ``BOUND_DIGITS`` decimals; None for any other value."""
    if not isinstance(value, Ball):
        return None
    return value.bounds(BOUND_DIGITS)


def first_violation(trace: Trace, prop: str) -> Violation | None:
    """The earliest violation of *prop* in *trace* (lowest step, then vehicle index)."""
    hits = [v for v in trace.violations if v.property == prop]
    return min(hits, key=lambda v: (v.step, v.vehicle)) if hits else None


def violation_dict(v: Violation) -> dict[str, Any]:
    m = exact_margin(v.margin)
    d = {"property": v.property, "step": int(v.step), "vehicle": int(v.vehicle),
         "margin": None if m is None else exact_text(m), "margin_float": float(v.margin), "detail": v.detail}
    b = margin_bounds(v.margin)
    if b is not None:
        d["margin_bounds"] = [exact_text(x) for x in b]
    return d


def run_exact(protocol: Protocol, params: Params, interp: Interpretation, scenario: Scenario) -> Trace:
    """The scenario simulated in exact rational arithmetic (``provesafe.sim.run(..., exact=True)``)."""
    from .. import sim

    return sim.run(scenario, protocol, params, interp, exact=True)


def check_exact(protocol: Protocol, params: Params, interp: Interpretation, scenario: Scenario, prop: str,
                *, recorded: Counterexample | None = None, protocol_matches: bool = True,
                source: str | None = None) -> ReplayResult:
    """Replay *scenario* exactly and report whether *prop* is violated (and how it compares with
    *recorded*)."""
    trace = run_exact(protocol, params, interp, scenario)
    hit = first_violation(trace, prop)
    others = [violation_dict(v) for v in sorted(trace.violations, key=lambda v: (v.step, v.vehicle))[:50]]
    meta = trace.meta if isinstance(trace.meta, dict) else {}
    if hit is None:
        msg = f"the exact replay shows no '{prop}' violation"
        until = meta.get("exact_until")
        if until is not None and until < scenario.steps:
            msg += (f" in steps 0..{until}: the replay stopped there ({meta.get('undecided') or 'not covered'}); "
                    "a float violation after that is not confirmed")
        return ReplayResult(prop, False, False, None, None, None, None, protocol_matches, msg, others, trace,
                            source)
    margin = exact_margin(hit.margin)
    bounds = margin_bounds(hit.margin)
    if bounds is not None:
        identical = (recorded is None or (recorded.step == hit.step and recorded.vehicle == hit.vehicle
                                          and recorded.margin_bounds is not None
                                          and recorded.margin_bounds[0] <= bounds[1]
                                          and bounds[0] <= recorded.margin_bounds[1]))
        msg = _hit_message(prop, int(hit.step), int(hit.vehicle), None, bounds, meta.get("interval_from"))
        if not protocol_matches:
            msg += "; the protocol definition has changed since the file was written (hash differs)"
        return ReplayResult(prop, True, identical, int(hit.step), int(hit.vehicle), None, float(hit.margin),
                            protocol_matches, msg, others, trace, source, bounds)
    if margin is None:
        msg = (f"the exact replay shows a '{prop}' violation at step {hit.step}, but its margin is not an exact "
               "rational; it is not counted as reproduced")
        return ReplayResult(prop, False, False, int(hit.step), int(hit.vehicle), None, float(hit.margin),
                            protocol_matches, msg, others, trace, source)
    identical = (recorded is None or (recorded.step == hit.step and recorded.vehicle == hit.vehicle
                                      and recorded.margin == margin))
    msg = _hit_message(prop, int(hit.step), int(hit.vehicle), margin)
    if recorded is not None and not identical:
        msg += (f"; recorded: step {recorded.step}, vehicle {recorded.vehicle}, margin "
                f"{'?' if recorded.margin is None else exact_text(recorded.margin)} m")
    if not protocol_matches:
        msg += "; the protocol definition has changed since the file was written (hash differs)"
    return ReplayResult(prop, True, identical, int(hit.step), int(hit.vehicle), margin, float(margin),
                        protocol_matches, msg, others, trace, source)


def _hit_message(prop: str, step: int, vehicle: int, margin: Fraction | None,
                 bounds: tuple[Fraction, Fraction] | None = None, interval_from: int | None = None) -> str:
    if bounds is not None:
        return (f"'{prop}' violated at step {step} by vehicle {vehicle}, margin {float(bounds[1]):.9g} m (exact "
                f"rational bounds {float(bounds[1] - bounds[0]):.1e} m apart), exact replay with interval "
                f"arithmetic (ball enclosures of the turning vehicle's pose from step {interval_from})")
    shown = "?" if margin is None else f"{exact_text(margin)} m ({float(margin):.6g} m)"
    return f"'{prop}' violated at step {step} by vehicle {vehicle}, margin {shown}, exact replay"


def resolve_protocol(cx: Counterexample) -> tuple[Protocol, bool]:
    """The counterexample's protocol (by id, or its recorded variant file) and whether its hash matches."""
    from ..catalog import get_protocol

    protocol = get_protocol(cx.protocol_file or cx.protocol_id) if cx.protocol_file else get_protocol(cx.protocol_id)
    return protocol, protocol.hash() == cx.protocol_hash


def replay(cx: Counterexample, *, protocol: Protocol | None = None, source: str | None = None) -> ReplayResult:
    """Re-run a counterexample in exact arithmetic and say whether it still reproduces, and whether the
    replayed violation is the recorded one (``mismatch`` lists every difference).

    A file whose initial state is outside the theorems' hypotheses (the exact replay shows an ``invariant``
    violation at step 0: some gap is below its rule distance from the start) reproduces nothing: it is not a
    counterexample to a claim about runs that start inside them.
    """
    if protocol is None:
        protocol, matches = resolve_protocol(cx)
    else:
        matches = protocol.hash() == cx.protocol_hash
    rr = check_exact(protocol, cx.params, cx.interpretation, cx.scenario, cx.property, recorded=cx,
                     protocol_matches=matches, source=source)
    rr.recorded = {"property": cx.property, **cx.recorded()}
    start = [v for v in (rr.trace.violations if rr.trace is not None else []) if v.property == "invariant"
             and v.step == 0]
    if start:
        v = start[0]
        m = exact_margin(v.margin)
        rr.hypotheses = False
        rr.reproduces = rr.identical = False
        rr.message = (f"the initial state is outside the theorems' hypotheses: at step 0 vehicle {v.vehicle} is "
                      f"closer than its rule distance (margin {exact_text(m) if m is not None else float(v.margin)}"
                      " m); a run that does not start inside them is no counterexample")
    rr.mismatch = _differences(rr.recorded, rr)
    if rr.mismatch:
        rr.identical = False
    return rr


def _differences(recorded: dict[str, Any], rr: ReplayResult) -> list[str]:
    if not rr.hypotheses:
        return ["the initial state is outside the theorems' hypotheses"]
    if not rr.reproduces:
        return [f"no '{recorded['property']}' violation in the exact replay"]
    got = rr.replayed()
    out = []
    for key in ("step", "vehicle"):
        if recorded[key] != got[key]:
            out.append(f"{key}: recorded {recorded[key]}, replayed {got[key]}")
    if recorded["margin"] != got["margin"]:
        out.append(f"margin: recorded {recorded['margin']}, replayed {got['margin']}")
    if (recorded["margin_bounds"] is None) != (got["margin_bounds"] is None):
        out.append(f"margin bounds: recorded {recorded['margin_bounds']}, replayed {got['margin_bounds']}")
    elif recorded["margin_bounds"] is not None and rr.margin_bounds is not None:
        lo, hi = (Fraction(x) for x in recorded["margin_bounds"])
        if not (lo <= rr.margin_bounds[1] and rr.margin_bounds[0] <= hi):
            out.append(f"margin bounds: recorded {recorded['margin_bounds']}, replayed {got['margin_bounds']} "
                       "(disjoint)")
    return out


def side_by_side(rr: ReplayResult) -> str:
    """Two lines: the recorded violation and the replayed one."""
    def line(d: dict[str, Any] | None) -> str:
        if not d or d.get("step") is None:
            return "none"
        margin = d.get("margin")
        if margin is None and d.get("margin_bounds"):
            lo, hi = d["margin_bounds"]
            margin = f"in [{float(Fraction(lo)):.9g}, {float(Fraction(hi)):.9g}]"
        return f"'{d.get('property')}' at step {d['step']}, vehicle {d['vehicle']}, margin {margin} m"

    return f"recorded: {line(rr.recorded)}\n  replayed: {line(rr.replayed() if rr.reproduces else None)}"


# -- load ----------------------------------------------------------------------------------------
def counterexample_from_dict(data: Any, *, source: str | None = None) -> Counterexample:
    """Validate a parsed counterexample file (raises InvalidCounterexample naming the field)."""
    src = Source(source)
    if not isinstance(data, dict):
        raise src.fail("(top level)", "must be a JSON object")
    required = ("schema", "protocol", "interpretation", "params", "property", "violation", "scenario")
    for key in required:
        if key not in data:
            raise src.fail(key, "is required but missing")
    known = (*required, "provesafe", "hash", "found", "replay")
    for key in data:
        if key not in known:
            raise src.fail(key, "is not a known key")
    if data["schema"] != SCHEMA and data["schema"] not in LEGACY_SCHEMAS:
        raise src.fail("schema", f"must be {SCHEMA!r}", data["schema"],
                       hint="The file was written by another provesafe version or is not a counterexample.")
    proto = data["protocol"]
    if not isinstance(proto, dict) or not isinstance(proto.get("id"), str) or not isinstance(proto.get("hash"), str):
        raise src.fail("protocol", "must be an object with text 'id' and 'hash'")
    pfile = proto.get("file")
    if pfile is not None and not isinstance(pfile, str):
        raise src.fail("protocol.file", "must be text", pfile)
    interp_t = data["interpretation"]
    if not isinstance(interp_t, dict) or not isinstance(interp_t.get("choices", {}), dict):
        raise src.fail("interpretation", "must be an object with 'choices' (ambiguity -> reading)")
    try:
        interp = Interpretation(dict(interp_t.get("choices", {})))
    except Exception as exc:  # UnknownName from Interpretation
        field = str(getattr(exc, "field", None) or "choices").removeprefix("interpretation.")
        raise src.fail(f"interpretation.{field}", getattr(exc, "message", str(exc)), getattr(exc, "value", None),
                       hint=getattr(exc, "hint", None)) from None
    params = params_from_json(data["params"], "params", src)
    prop = data["property"]
    if prop not in PROPERTIES:
        raise src.fail("property", f"must be one of {', '.join(PROPERTIES)}", prop)
    viol = data["violation"]
    if not isinstance(viol, dict):
        raise src.fail("violation", "must be an object with step, vehicle, margin")
    for key in ("step", "vehicle"):
        if isinstance(viol.get(key), bool) or not isinstance(viol.get(key), int) or viol[key] < 0:
            raise src.fail(f"violation.{key}", "must be a whole number >= 0", viol.get(key))
    margin = None if viol.get("margin") is None else parse_exact(viol["margin"], "violation.margin", src)
    mfloat = viol.get("margin_float", float(margin) if margin is not None else float("nan"))
    if isinstance(mfloat, bool) or not isinstance(mfloat, (int, float, str)):
        raise src.fail("violation.margin_float", "must be a number", mfloat)
    try:
        mfloat = float(mfloat)
    except ValueError:
        raise src.fail("violation.margin_float", "must be a number", mfloat) from None
    bounds = None
    if viol.get("margin_bounds") is not None:
        mb = viol["margin_bounds"]
        if not isinstance(mb, list) or len(mb) != 2:
            raise src.fail("violation.margin_bounds", "must be a list of two exact numbers [lower, upper]", mb)
        lo_b = parse_exact(mb[0], "violation.margin_bounds[0]", src)
        hi_b = parse_exact(mb[1], "violation.margin_bounds[1]", src)
        if lo_b > hi_b:
            raise src.fail("violation.margin_bounds", "must have lower <= upper", mb)
        bounds = (lo_b, hi_b)
    arith = viol.get("arithmetic", "interval" if bounds is not None else "exact")
    if arith not in ("exact", "interval") or (arith == "interval") != (bounds is not None):
        raise src.fail("violation.arithmetic", "must be 'interval' exactly when margin_bounds is given", arith)
    detail = viol.get("detail", "")
    if not isinstance(detail, str):
        raise src.fail("violation.detail", "must be text", detail)
    scenario = scenario_from_json(data["scenario"], "scenario", src)
    if viol["vehicle"] >= len(scenario.vehicles):
        raise src.fail("violation.vehicle", f"there are only {len(scenario.vehicles)} vehicles", viol["vehicle"])
    if viol["step"] > scenario.steps:
        raise src.fail("violation.step", f"is after the last step of the scenario ({scenario.steps})", viol["step"])
    found_t = data.get("found", {})
    if not isinstance(found_t, dict):
        raise src.fail("found", "must be an object")
    found = Found(str(found_t.get("engine", "hunt")), found_t.get("seed") if isinstance(found_t.get("seed"), int)
                  else None, str(found_t.get("phase", "generate")),
                  found_t.get("examples") if isinstance(found_t.get("examples"), int) else None,
                  found_t.get("scenario_kind") if isinstance(found_t.get("scenario_kind"), str) else None)
    version = data.get("provesafe", __version__)
    cx = Counterexample(proto["id"], proto["hash"], interp, params, prop, scenario, viol["step"], viol["vehicle"],
                        margin, mfloat, detail, found, pfile, str(version), bounds, str(data["schema"]))
    validate_model(cx, src)
    if "hash" in data and data["hash"] != cx.short_hash():
        raise src.fail("hash", f"does not match the content (expected {cx.short_hash()}); the file was edited",
                       data["hash"], hint="Remove the 'hash' key to accept an edited file, or restore it.")
    return cx


def validate_model(cx: Counterexample, src: Source) -> None:
    """The scenario is a run of the model with these params (InvalidCounterexample naming the field otherwise).

    Every vehicle's speed is within [0, v_max] of its class (eqs. (3)-(4)) and its position within
    +-``MAX_POSITION``; no two vehicles of a lane start at the same position; a lane change targets a lane next
    to the vehicle's and is requested within the run; every commanded acceleration is admissible: an HV's within
    [a^h_min, a^h_max], a front vehicle's within [a_min, a_max] of its class, and in a single-lane run no
    harder than the protocol lets the front vehicle brake (``ScenarioSpace.front_brake_limit``: an IV followed
    by an HV brakes with a^h_min at most, Theorem 2 (ii)); the run is short enough to replay exactly.
    """
    sc, p = cx.scenario, cx.params
    field = "scenario"
    if len(sc.vehicles) * sc.steps > MAX_REPLAY_WORK:
        raise src.fail(f"{field}.steps", f"{len(sc.vehicles)} vehicles x {sc.steps} slots is more than "
                       f"{MAX_REPLAY_WORK} vehicle-slots: an exact replay of it would not end in reasonable time",
                       sc.steps)
    seen: dict[tuple[int, Fraction], int] = {}
    for i, v in enumerate(sc.vehicles):
        f = f"{field}.vehicles[{i}]"
        vmax = p.vehicle(v.cls).v_max
        if not 0 <= v.v <= vmax:
            raise src.fail(f"{f}.v", f"an {v.cls.upper()}'s speed must be within [0, v_max] = [0, {exact_text(vmax)}] "
                           "m/s (eqs. (3)-(4))", exact_text(v.v))
        if abs(v.x) > MAX_POSITION:
            raise src.fail(f"{f}.x", f"a position must be within +-{exact_text(MAX_POSITION)} m", exact_text(v.x))
        if (v.lane, v.x) in seen:
            raise src.fail(f"{f}.x", f"vehicle {seen[(v.lane, v.x)]} starts at the same position in lane {v.lane}",
                           exact_text(v.x))
        seen[(v.lane, v.x)] = i
        if v.target_lane is not None and abs(v.target_lane - v.lane) != 1:
            raise src.fail(f"{f}.target_lane", f"must be a lane next to the vehicle's lane {v.lane} (one lane change)",
                           v.target_lane)
        if v.request_at is not None and (v.target_lane is None or v.request_at > sc.steps):
            raise src.fail(f"{f}.request_at", "needs a target_lane and must be within the run", v.request_at)
    if sc.desired_speed is not None and not 0 <= sc.desired_speed <= max(p.iv.v_max, p.hv.v_max):
        raise src.fail(f"{field}.desired_speed", "must be within [0, v_max] (m/s)", exact_text(sc.desired_speed))
    if sc.platoon_spacing is not None and not 0 <= sc.platoon_spacing <= 1000:
        raise src.fail(f"{field}.platoon_spacing", "must be within [0, 1000] m", exact_text(sc.platoon_spacing))
    for k, segs in sc.hv_actions.items():
        for j, seg in enumerate(segs):
            if not p.hv.a_min <= seg.accel <= p.hv.a_max:
                raise src.fail(f"{field}.hv_actions.{k}[{j}].accel", "an HV's acceleration must be within "
                               f"[a_min, a_max] = [{exact_text(p.hv.a_min)}, {exact_text(p.hv.a_max)}] m/s^2",
                               exact_text(seg.accel))
    protocol = _protocol_for(cx)
    if protocol is not None:  # its expressions must be real on the domain of these params (else no replay)
        from ..domain import check_domain
        from ..errors import ProvesafeError

        try:
            check_domain(protocol, p)
        except ProvesafeError as exc:
            raise src.fail("protocol", f"cannot be replayed with these params: {exc.paragraph()}") from None
    lanes = {v.lane for v in sc.vehicles}
    single = lanes == {0} and all(v.target_lane is None for v in sc.vehicles)
    for lane, segs in sc.leader.items():
        if lane not in lanes:
            raise src.fail(f"{field}.leader.{lane}", f"no vehicle is in lane {lane}")
        column = sorted((v for v in sc.vehicles if v.lane == lane), key=lambda v: v.x, reverse=True)
        front = column[0]
        vc = p.vehicle(front.cls)
        lo = vc.a_min
        if single and protocol is not None:
            from .strategies import ScenarioSpace

            space = ScenarioSpace(protocol, (p,), cx.interpretation)
            lo = space.front_brake_limit(p, [v.cls for v in column], [v.platoon for v in column])
        for j, seg in enumerate(segs):
            if not lo <= seg.accel <= vc.a_max:
                raise src.fail(f"{field}.leader.{lane}[{j}].accel", f"the front vehicle (an {front.cls.upper()}) may "
                               f"accelerate within [{exact_text(lo)}, {exact_text(vc.a_max)}] m/s^2 (its class and "
                               "the protocol's braking for it)", exact_text(seg.accel))


def _protocol_for(cx: Counterexample) -> Protocol | None:
    """The file's protocol, or None when it cannot be rebuilt (then only the class limits are checked here; the
    replay itself reports the protocol)."""
    from ..errors import ProvesafeError

    try:
        return resolve_protocol(cx)[0]
    except ProvesafeError:
        return None


def load_counterexample(path: str | Path) -> Counterexample:
    """Read and validate a counterexample JSON file (size, JSON limits, schema, then the model)."""
    from ..safeio import load_json

    src = str(path)
    data = load_json(path, lambda msg: InvalidCounterexample(msg, source=src,
                                                             hint="See docs/formats.md#counterexample."),
                     max_bytes=MAX_FILE_BYTES)
    return counterexample_from_dict(data, source=src)


def iter_files(root: str | Path) -> list[Path]:
    """Every counterexample file under *root* (``*/*/*.json``), sorted."""
    root = Path(root)
    if root.is_file():
        return [root]
    return sorted(p for p in root.rglob("*.json") if p.is_file())


# -- save ----------------------------------------------------------------------------------------
@dataclass
class WriteResult:
    """What writing a counterexample did: ``created`` is False when the same file already existed."""

    path: Path
    created: bool
    png: Path | None
    replay: ReplayResult


def with_replay(cx: Counterexample, rr: ReplayResult) -> Counterexample:
    """The counterexample with its violation fields taken from an exact replay."""
    assert rr.reproduces and rr.step is not None and rr.vehicle is not None
    return replace(cx, step=rr.step, vehicle=rr.vehicle, margin=rr.margin, margin_bounds=rr.margin_bounds,
                   margin_float=(float(rr.margin) if rr.margin is not None else
                                 rr.margin_float if rr.margin_float is not None else float("nan")))


def write_counterexample(cx: Counterexample, out_dir: str | Path, *, protocol: Protocol | None = None,
                         checked: ReplayResult | None = None, plot: bool = True) -> WriteResult:
    """Write ``out_dir/<protocol>/<property>/<hash>.json`` (+ ``.png``), after an exact re-check.

    checked: an exact replay already made of this very scenario (it is re-done otherwise). Raises
    ValueError when the exact replay does not reproduce the violation: such a file is never written.
    """
    if checked is None or checked.property != cx.property:
        checked = replay(cx, protocol=protocol)
    if not checked.reproduces:
        raise ValueError(f"not written: {checked.message}")
    cx = with_replay(cx, checked)
    checked.identical = True
    meta = checked.trace.meta if checked.trace is not None and isinstance(checked.trace.meta, dict) else {}
    checked.message = _hit_message(cx.property, cx.step, cx.vehicle, cx.margin, cx.margin_bounds,
                                   meta.get("interval_from"))
    path = Path(out_dir) / cx.relative_path()
    created = not path.exists()
    write_json_atomic(path, cx.to_dict(checked))
    png = None
    if plot and checked.trace is not None:
        png = path.with_suffix(".png")
        try:
            write_plot(checked.trace, png, title=f"{cx.protocol_id}: {cx.property} at step {cx.step}")
        except Exception:  # a figure is a convenience; the JSON is the record
            png = None
    return WriteResult(path, created, png, checked)


def write_plot(trace: Trace, path: str | Path, *, title: str = "") -> None:
    """A PNG of the trace: the simulator's plot if it has one, else positions, speeds and gaps."""
    from .plot import plot_trace

    data = plot_trace(trace, title=title)
    write_atomic(path, data)

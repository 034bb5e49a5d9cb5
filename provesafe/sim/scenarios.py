"""Scenario builders: two vehicles, a single-lane line of N vehicles, and the paper's Fig. 4 / Fig. 5.

Fig. 4 (Section IV): one lane, IVs spread uniformly among HVs, all at 5 m/s with 5 m spacing;
consecutive IVs form a platoon (the join objective of Table I with intra-platoon spacing 2.5 m); the
front vehicle keeps 5 m/s; HVs track their initial speed. **Throughput definition used here:** the
steady-state flow q = 3600 * mean speed / mean spacing [vehicles/hour], with the mean spacing
(x_front - x_last)/(n - 1) measured at the end of the run (after the platoons have formed; the
result records whether every intra-platoon gap is within 0.1 m of 2.5 m).

Fig. 5 (Section IV): six vehicles on lanes 1, 0, -1 at 10 m/s and 17 m spacing; the first vehicle
of lane 1 targets lane 0, that of lane 0 targets lane 1, that of lane -1 targets lane 0 (layout and the
choice of HVs / IVs: ``FIG5_LAYOUT``). ``run_named(name, ...)`` runs ``fig4`` or ``fig5`` and returns a
``ScenarioResult`` (summary paragraph, figures, JSON-ready data) -- the form the report consumes.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from ..interpretations import Interpretation
from ..params import Params
from ..protocol import Protocol
from .api import Scenario, Segment, Trace, VehicleSpec

SCENARIOS = ("fig4", "fig5", "two-vehicle", "stopped-leader")


def two_vehicle(*, gap: Any = 10, v: Any = 10, vL: Any = 10, lead_accel: Any = 0, lead_slots: int = 0,
                steps: int = 100, follower: str = "iv", leader: str = "iv", iv_choice: str = "max-feasible",
                name: str = "two-vehicle") -> Scenario:
    """A leader at x = gap and a follower at x = 0 [m] with speeds vL, v [m/s]; the leader commands
    ``lead_accel`` [m/s^2] for ``lead_slots`` slots, then keeps its speed."""
    segs = (Segment(Fraction(lead_accel), lead_slots),) if lead_slots else ()
    return Scenario(name, (VehicleSpec(leader, Fraction(gap), Fraction(vL)), VehicleSpec(follower, Fraction(0),
                                                                                           Fraction(v))),
                    steps, leader={0: segs}, iv_choice=iv_choice)


def line(classes: Sequence[str], *, spacing: Any = 5, speed: Any = 5, steps: int = 100,
         iv_choice: str = "optimal", objective: str = "join", platoons: bool = True,
         leader: Sequence[Segment] = (), platoon_spacing: Any = Fraction(5, 2), name: str = "line",
         gaps: Sequence[Any] | None = None, speeds: Sequence[Any] | None = None) -> Scenario:
    """N vehicles in one lane, front first (``classes[0]`` leads); consecutive IVs share a platoon id
    when ``platoons``. gaps/speeds override the uniform spacing [m] / speed [m/s] per vehicle."""
    n = len(classes)
    gaps = [Fraction(spacing)] * (n - 1) if gaps is None else [Fraction(g) for g in gaps]
    speeds = [Fraction(speed)] * n if speeds is None else [Fraction(s) for s in speeds]
    xs = [Fraction(0)] * n
    for i in range(n - 2, -1, -1):
        xs[i] = xs[i + 1] + gaps[i]
    ids: list[str | None] = []
    run_id = 0
    for i, c in enumerate(classes):
        if c == "iv" and platoons:
            if i > 0 and classes[i - 1] == "iv":
                ids.append(ids[-1])
            else:
                run_id += 1
                ids.append(f"p{run_id}")
        else:
            ids.append(None)
    vehicles = tuple(VehicleSpec(c, xs[i], speeds[i], platoon=ids[i]) for i, c in enumerate(classes))
    return Scenario(name, vehicles, steps, leader={0: tuple(leader)}, iv_choice=iv_choice, objective=objective,
                    platoon_spacing=Fraction(platoon_spacing))


def spread(n: int, n_iv: int) -> list[str]:
    """n classes with n_iv IVs spread uniformly (Bresenham), front first."""
    return ["iv" if (i + 1) * n_iv // n > i * n_iv // n else "hv" for i in range(n)]


def fig4_scenario(share: float, *, n: int = 12, steps: int = 1000) -> Scenario:
    """One Fig. 4 run: IV share in [0, 1]."""
    n_iv = round(share * n)
    return line(spread(n, n_iv), spacing=5, speed=5, steps=steps, iv_choice="optimal", objective="join",
                name=f"fig4-{round(share * 100)}")


@dataclass
class ThroughputPoint:
    """Fig. 4 point: IV share, flow [veh/h], mean spacing [m], mean speed [m/s], platoons formed."""

    share: float
    throughput: float
    spacing: float
    speed: float
    formed: bool
    seconds: float
    violations: dict[str, ViolationSummary] = field(default_factory=dict)


@dataclass(frozen=True)
class ViolationSummary:
    """A monitored property broken in a run (float run): how often, and its first step and vehicle."""

    count: int
    first_step: int
    first_vehicle: int
    worst_margin: float

    @staticmethod
    def of(trace: Trace) -> dict[str, ViolationSummary]:
        """Per property, the violations the monitors recorded in *trace*."""
        out: dict[str, ViolationSummary] = {}
        for prop in sorted({v.property for v in trace.violations}):
            vs = [v for v in trace.violations if v.property == prop]
            first = min(vs, key=lambda v: (v.step, v.vehicle))
            out[prop] = ViolationSummary(len(vs), first.step, first.vehicle, min(float(v.margin) for v in vs))
        return out


def throughput(trace: Trace, spacing: float = 2.5) -> tuple[float, float, float, bool]:
    """(flow [veh/h], mean spacing [m], mean speed [m/s], formed) at the last step (module docstring)."""
    x = np.asarray(trace.x[-1], dtype=float)
    v = np.asarray(trace.v[-1], dtype=float)
    n = len(x)
    mean_spacing = (x.max() - x.min()) / (n - 1)
    specs = trace.scenario.vehicles
    formed = True
    for i in range(1, n):
        if specs[i].platoon is not None and specs[i].platoon == specs[i - 1].platoon:
            formed &= abs((x[i - 1] - x[i]) - spacing) <= 0.1
    return 3600 * float(v.mean()) / mean_spacing, float(mean_spacing), float(v.mean()), bool(formed)


def fig4(protocol: Protocol, params: Params, interp: Interpretation | None = None, *, short: bool = False,
         shares: Sequence[float] | None = None, reference: bool = False,
         lockstep: bool = True) -> list[ThroughputPoint]:
    """The Fig. 4 sweep (IV share 0..100 % in 10 % steps, 12 vehicles, 1000 slots = 10 s);
    short: 4 vehicles, 400 slots, shares 0, 50, 100 %. lockstep (fast path): the shares run side by side
    with their MPC solves batched together (``mpc.run_lockstep``; every problem is still solved on its
    own, so the traces are those of one-by-one runs up to rounding); ``seconds`` is then each run's wall time."""
    from ..mpc import run_lockstep
    from . import run

    if shares is None:
        shares = [0.0, 0.5, 1.0] if short else [k / 10 for k in range(11)]
    n, steps = (4, 400) if short else (12, 1000)
    scenarios = [fig4_scenario(share, n=n, steps=steps) for share in shares]
    if reference or not lockstep:
        traces = [run(sc, protocol, params, interp, reference=reference) for sc in scenarios]
    else:
        for sc in scenarios:  # compile the MPC models once, before the threads start
            run(replace(sc, steps=0), protocol, params, interp)
        traces = run_lockstep([functools.partial(_run_with, sc, protocol, params, interp) for sc in scenarios])
    out = []
    for share, sc, tr in zip(shares, scenarios, traces, strict=True):
        q, s, v, formed = throughput(tr, float(sc.platoon_spacing or Fraction(5, 2)))
        out.append(ThroughputPoint(share, q, s, v, formed, float(tr.meta["seconds"]), ViolationSummary.of(tr)))
    return out


def _run_with(sc: Scenario, protocol: Protocol, params: Params, interp: Interpretation | None, solver: Any) -> Trace:
    from . import run

    return run(sc, protocol, params, interp, solver=solver)


FIG5_HV_ACCEL = Fraction(4)
"""Fig. 5: the lane-0 HV accelerates with 4 m/s^2 for 2.5 s (to 20 m/s, then holds) to pass the others [m/s^2]."""
FIG5_HV_REQUEST = 450
"""Fig. 5: the slot at which the lane-0 HV switches its turn light on (lane-change request to lane 1)."""
FIG5_LAYOUT = (
    "Vehicles (index: class, lane, x [m], target): 0: IV, lane 1, 34, -> 0; 1: IV, lane 1, 17; "
    "2: HV, lane 0, 17, -> 1 (turn light on at slot 450); 3: IV, lane 0, 0; 4: IV, lane -1, 17, -> 0; "
    "5: IV, lane -1, 0. All at 10 m/s, 17 m apart in each lane; the HV accelerates with 4 m/s^2 for 2.5 s "
    "to 20 m/s and holds it, so that it passes the first vehicles of lanes 1 and -1 (Section IV: 'wait until "
    "the first vehicle in lane 0 passes them'). Only the lane-0 leader is an HV: with the literal sets any HV "
    "behind an IV within v_max T + d_s(v_max, a_min) of it (58 m for the literal T, 163 m for T = -v/a_min) "
    "blocks condition (iv) for good, so a second HV at 17 m would make the lane changes the paper shows "
    "impossible.")


def fig5_scenario(*, steps: int = 800, hv_request: int = FIG5_HV_REQUEST) -> Scenario:
    """Fig. 5 (Section IV): six vehicles on lanes 1 / 0 / -1 at 10 m/s, 17 m apart; the first vehicle of lane 1
    targets lane 0, that of lane 0 (an HV) lane 1, that of lane -1 lane 0. The paper does not say which vehicles
    are HVs; the layout chosen and why is ``FIG5_LAYOUT``. steps: slots of h (800 = 8 s)."""
    v = Fraction(10)
    vehicles = (
        VehicleSpec("iv", Fraction(34), v, lane=1, target_lane=0, request_at=0),
        VehicleSpec("iv", Fraction(17), v, lane=1),
        VehicleSpec("hv", Fraction(17), v, lane=0, target_lane=1, request_at=hv_request),
        VehicleSpec("iv", Fraction(0), v, lane=0),
        VehicleSpec("iv", Fraction(17), v, lane=-1, target_lane=0, request_at=0),
        VehicleSpec("iv", Fraction(0), v, lane=-1),
    )
    return Scenario("fig5", vehicles, steps,
                    hv_actions={2: (Segment(FIG5_HV_ACCEL, 250), Segment(Fraction(0), 10**6))},
                    iv_choice="optimal", objective="follow", desired_speed=v)


FIG5_STEPS = {"short": 640, "full": 800}
"""Fig. 5 run lengths [slots]: the short (CI) form ends after the HV's lane change completes (slot 628 with the
paper's parameters); the full form runs 8 s."""


@dataclass
class ScenarioResult:
    """What ``run_named`` returns: a one-paragraph ``summary``, the ``figures`` written ((path, caption)), and
    the data (``to_dict()``: JSON-ready)."""

    name: str
    summary: str
    figures: list[tuple[str, str]]
    data: dict[str, Any]
    trace: Trace | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "summary": self.summary,
                "figures": [{"path": p, "caption": c} for p, c in self.figures], **self.data}


def run_named(name: str, protocol: Protocol, params: Params, interp: Interpretation | None = None, *,
              short: bool = False, out_dir: str | Path | None = None) -> ScenarioResult:
    """Run the named Section IV scenario ``fig4`` or ``fig5``; with *out_dir*, write its figures there."""
    from ..errors import UnknownName

    out = None if out_dir is None else Path(out_dir)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    if name == "fig4":
        return _run_fig4(protocol, params, interp, short, out)
    if name == "fig5":
        return _run_fig5(protocol, params, interp, short, out)
    raise UnknownName(f"{name!r} is not a named Section IV scenario", field="scenario", value=name,
                      hint="Use fig4 or fig5.")


def _run_fig4(protocol: Protocol, params: Params, interp: Interpretation | None, short: bool,
              out: Path | None) -> ScenarioResult:
    from .plots import plot_fig4

    points = fig4(protocol, params, interp, short=short)
    figures = []
    if out is not None:
        path = plot_fig4(points, out / "fig4-throughput.png")
        figures.append((str(path), "Fig. 4: throughput [veh/h] against the IV share (3600 v / mean spacing)"))
    hv_only = points[0].throughput
    best = max(points, key=lambda p: p.throughput)
    text = (f"Fig. 4 ({'short' if short else 'full'} sweep, {len(points)} IV shares): throughput "
            f"{hv_only:.0f} veh/h with HVs only, highest {best.throughput:.0f} veh/h at {100 * best.share:.0f} % IVs; "
            f"platoons formed at 2.5 m in {sum(p.formed for p in points)} of {len(points)} runs. Throughput is "
            "3600 x mean speed / mean spacing at the last step. " + _fig4_monitors(points, float(params.h)))
    data = {"throughput_definition": "3600 * mean speed / mean spacing at the last step",
            "throughput": [{"share": p.share, "throughput": p.throughput, "spacing": p.spacing, "speed": p.speed,
                            "formed": p.formed,
                            "violations": {k: asdict(v) for k, v in p.violations.items()}} for p in points]}
    return ScenarioResult("fig4", text, figures, data)


def _fig4_monitors(points: Sequence[ThroughputPoint], h: float) -> str:
    """One sentence on what the monitors recorded in the Fig. 4 runs (float runs, not exact evidence)."""
    parts = [f"{100 * p.share:.0f} % IVs: {prop} x{vs.count} (first at {vs.first_step * h:.2f} s, vehicle "
             f"{vs.first_vehicle}, worst margin {vs.worst_margin:.2g} m)"
             for p in points for prop, vs in p.violations.items()]
    if not parts:
        return "Monitors (float runs): no violation."
    return "Monitors (float runs; exact evidence is the hunt's): " + "; ".join(parts) + "."


def _run_fig5(protocol: Protocol, params: Params, interp: Interpretation | None, short: bool,
              out: Path | None) -> ScenarioResult:
    from . import run
    from .plots import plot_fig5, plot_lane_strip

    sc = fig5_scenario(steps=FIG5_STEPS["short" if short else "full"])
    trace = run(sc, protocol, params, interp)
    figures = []
    if out is not None:
        p1 = plot_fig5(trace, out / "fig5-snapshots.png")
        p2 = plot_lane_strip(trace, out / "fig5-lanes.png")
        figures += [(str(p1), "Fig. 5: snapshots (triangles HVs, squares IVs; colour = FSM state)"),
                    (str(p2), "Fig. 5: lane position against x over the run")]
    changes = trace.meta["lane_changes"]
    props = sorted({v.property for v in trace.violations})
    parts = [f"vehicle {c['vehicle']} ({c['cls'].upper()}) {c['from']}->{c['to']} at "
             f"{c['start_step'] * float(params.h):.2f} s" + ("" if c["end_step"] is None else
                                                            f" (done {c['end_step'] * float(params.h):.2f} s)")
             for c in changes]
    waiting = trace.meta["still_waiting"]
    T = [c["T"] for c in changes if "T" in c]
    text = (f"Fig. 5 ({'short' if short else 'full'}, {sc.steps} slots; float run): lane changes "
            f"{'; '.join(parts) if parts else 'none'}."
            + (f" Still waiting at the end: {waiting} (blocked: {trace.meta['blocked']})." if waiting else "")
            + f" Violations: {', '.join(props) if props else 'none'}."
            + (f" Condition (iv) used T = {min(T):.3g} s (lemma2.sign={trace.meta['lemma2_reading']})." if T else "")
            + " " + FIG5_LAYOUT)
    data = {"layout": FIG5_LAYOUT, "lane_changes": changes, "still_waiting": waiting,
            "blocked": trace.meta["blocked"], "violations": props, "min_margin": trace.meta["min_margin"],
            "audit": trace.meta["audit"], "steering": trace.meta["steering"], "steps": sc.steps}
    return ScenarioResult("fig5", text, figures, data, trace)

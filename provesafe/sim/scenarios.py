"""Scenario builders: two vehicles, a single-lane line of N vehicles, and the paper's Fig. 4 / Fig. 5.

Fig. 4 (Section IV): one lane, IVs spread uniformly among HVs, all at 5 m/s with 5 m spacing;
consecutive IVs form a platoon (the join objective of Table I with intra-platoon spacing 2.5 m); the
front vehicle keeps 5 m/s; HVs track their initial speed. **Throughput definition used here:** the
steady-state flow q = 3600 * mean speed / mean spacing [vehicles/hour], with the mean spacing
(x_front - x_last)/(n - 1) measured at the end of the run (after the platoons have formed; the
result records whether every intra-platoon gap is within 0.1 m of 2.5 m).

Fig. 5 (Section IV): six vehicles on lanes 1, 0, -1 at 10 m/s and 17 m spacing; the first vehicle
of lane 1 targets lane 0, that of lane 0 targets lane 1, that of lane -1 targets lane 0.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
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
         shares: Sequence[float] | None = None, reference: bool = False) -> list[ThroughputPoint]:
    """The Fig. 4 sweep (IV share 0..100 % in 10 % steps, 12 vehicles, 1000 slots = 10 s);
    short: 4 vehicles, 400 slots, shares 0, 50, 100 %."""
    from . import run

    if shares is None:
        shares = [0.0, 0.5, 1.0] if short else [k / 10 for k in range(11)]
    n, steps = (4, 400) if short else (12, 1000)
    out = []
    for share in shares:
        sc = fig4_scenario(share, n=n, steps=steps)
        tr = run(sc, protocol, params, interp, reference=reference)
        q, s, v, formed = throughput(tr, float(sc.platoon_spacing or Fraction(5, 2)))
        out.append(ThroughputPoint(share, q, s, v, formed, float(tr.meta["seconds"])))
    return out


def fig5_scenario(*, steps: int = 600) -> Scenario:
    """Fig. 5: six vehicles, lanes 1/0/-1, 10 m/s, 17 m spacing; target lanes of Section IV.

    The paper's figure (triangles HVs, squares IVs) is not in the source; from the text, the first
    vehicle of lane 0 is an HV (the HV rule governs it) and the first vehicles of lanes 1 and -1 are
    IVs (the lane-change protocol governs them); the second vehicle of each lane is taken of the
    other class. The lane-0 leader starts 17 m behind the others and is faster (it passes them).
    """
    v = Fraction(10)
    vehicles = (
        VehicleSpec("iv", Fraction(34), v, lane=1, target_lane=0, request_at=0),
        VehicleSpec("hv", Fraction(17), v, lane=1),
        VehicleSpec("hv", Fraction(17), v, lane=0, target_lane=1, request_at=0),
        VehicleSpec("iv", Fraction(0), v, lane=0),
        VehicleSpec("iv", Fraction(34), v, lane=-1, target_lane=0, request_at=0),
        VehicleSpec("hv", Fraction(17), v, lane=-1),
    )
    return Scenario("fig5", vehicles, steps, hv_actions={2: (Segment(Fraction(2), 200),)}, iv_choice="optimal",
                    objective="follow")

"""Single-lane scenario kinds (Section II): a chain of vehicles on one lane at the theorems' initial conditions.

``pair``, ``hv-follower``, ``iv-hv``, ``platoon-hv``, ``chain`` (``terms.SINGLE_LANE_KINDS``): classes,
speeds, every gap at its rule-table distance (Theorems 1-2) plus a slack, the front vehicle's segments,
the HVs' behaviours, the IVs' choice among feasible MPC (5) solutions and the run length.
"""

from __future__ import annotations

from fractions import Fraction

from ..params import Params
from ..sim.api import Scenario, Segment, VehicleSpec
from .behaviours import hv_behaviour, leader_segments, slot_count
from .choosers import Chooser
from .terms import SLACK_DEN, SPEED_DEN, Case, SpaceTerms


def draw_single_lane(space: SpaceTerms, c: Chooser, p: Params, kind: str) -> Case:
    """One single-lane scenario of *kind*: classes, speeds, gaps at the hypothesis boundary, behaviours."""
    classes, platoons = _classes(c, kind)
    speeds = space.speeds(p)
    v_top = min(p.iv.v_max, p.hv.v_max)
    if c.bias(("same", "free"), "speed pattern", ("free",)) == "same":
        vs = [c.number(Fraction(0), v_top, SPEED_DEN, "v", speeds)] * len(classes)
    else:
        vs = [c.number(Fraction(0), v_top, SPEED_DEN, f"v[{i}]", speeds) for i in range(len(classes))]
    notes = []
    gaps: list[Fraction] = []
    floor = space.collision_threshold(p) + Fraction(1, 100)
    for i in range(1, len(classes)):
        key = space.rule_key(classes, i, platoons)
        vF = vs[i + 1] if i + 1 < len(classes) else Fraction(0)
        d = space.hypothesis_gap(p, key, classes[i], vs[i], vs[i - 1], vF)
        slack = c.number(Fraction(0), space.slack_max, SLACK_DEN, f"slack[{i}]", space.slacks(p))
        gap = max(d, floor) + slack
        gaps.append(gap)
        notes.append(f"{i}: {key}, D = {d}")
    xs = [sum(gaps, Fraction(0))]
    for g in gaps:
        xs.append(xs[-1] - g)
    vehicles = tuple(VehicleSpec(classes[i], xs[i], vs[i], 0, None, None, platoons[i]) for i in range(len(classes)))
    lead_segs = leader_segments(space, c, p, classes[0], vs[0], space.front_brake_limit(p, classes, platoons))
    hv_actions: dict[int, tuple[Segment, ...]] = {}
    for i in range(1, len(classes)):
        if classes[i] == "hv":
            segs = hv_behaviour(space, c, p, i)
            if segs:
                hv_actions[i] = segs
    choice = c.choice(space.iv_choices, "iv_choice")
    used = sum(s.slots for s in lead_segs)
    tail = int(c.number(Fraction(0), Fraction(space.max_steps), 1, "tail", [Fraction(t) for t in
                                                                         (p.horizon, 0, 1, 5, 50)]))
    steps = max(1, min(space.max_steps, used + tail))
    if not lead_segs:
        steps = max(1, min(space.max_steps, slot_count(space, c, "steps")))
    sc = Scenario(f"hunt-{kind}", vehicles, steps, {0: lead_segs} if lead_segs else {}, hv_actions, choice)
    return Case(kind, p, sc, tuple(notes))


def _classes(c: Chooser, kind: str) -> tuple[list[str], list[str | None]]:
    """The classes front first, and the platoon tag of each vehicle (None: no platoon)."""
    if kind == "pair":
        return [c.choice(("iv", "hv"), "leader class"), "iv"], [None, None]
    if kind == "hv-follower":
        return [c.choice(("iv", "hv"), "leader class"), "hv"], [None, None]
    if kind == "iv-hv":
        return [c.choice(("iv", "hv"), "leader class"), "iv", "hv"], [None, None, None]
    if kind == "platoon-hv":
        return [c.choice(("iv", "hv"), "leader class"), "iv", "iv", "hv"], [None, "p1", "p1", None]
    n = c.choice((3, 4), "chain length")
    classes = [c.choice(("iv", "hv"), f"class[{i}]") for i in range(n)]
    return classes, [None] * n

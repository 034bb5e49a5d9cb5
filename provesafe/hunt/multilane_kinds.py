"""Multi-lane scenario kinds (Section III, run on ``provesafe.sim.multilane``).

``ml-hv-light`` (an HV turns its light on next to an IV in the target lane), ``ml-iv-change`` (an IV
requests a lane change into a lane with a vehicle pair, offsets at and around condition (i)'s boundary),
``ml-fig5`` (the Fig. 5 layout with classes, speeds, gaps and request slots drawn): every lane's gaps at
the multi-lane following distance of its row plus a slack (the initial conditions of Theorems 3-4).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from fractions import Fraction

from ..params import Params
from ..sim.api import Scenario, Segment, VehicleSpec
from ..sim.lanechange import _rhs
from .behaviours import hv_behaviour, leader_segments
from .choosers import Chooser
from .terms import SLACK_DEN, SPEED_DEN, Case, SpaceTerms


def _subject_column(space: SpaceTerms, c: Chooser, p: Params, lane: int, speed: Callable[[str], Fraction],
                    notes: list[str]) -> tuple[list[VehicleSpec], int]:
    """The subject IV's lane: an optional leader and follower (class drawn) around the IV, front at x = 0;
    returns the column and the subject's index in it."""
    lead = c.choice((None, "iv", "hv"), "leader class")
    back = c.choice((None, "iv", "hv"), "follower class")
    classes = [k for k in (lead, "iv", back) if k is not None]
    vs = [speed(f"v{lane}[{i}]") for i in range(len(classes))]
    return _column(space, c, p, lane, classes, vs, Fraction(0), f"l{lane}-", notes), (1 if lead else 0)


def _column(space: SpaceTerms, c: Chooser, p: Params, lane: int, classes: Sequence[str], vs: Sequence[Fraction],
            x_front: Fraction, tag: str, notes: list[str]) -> list[VehicleSpec]:
    """One lane's vehicles, front first, each at the multi-lane following distance of its row
    (``Protocol.rule_key('multi', ...)``: the initial condition of Theorems 3-4) plus a slack."""
    floor = space.collision_threshold(p) + Fraction(1, 100)
    xs = [x_front]
    for i in range(1, len(classes)):
        follower = classes[i + 1] if i + 1 < len(classes) else None
        key = space.protocol.rule_key("multi", classes[i], classes[i - 1], follower, space.interp)
        vF = vs[i + 1] if i + 1 < len(classes) else Fraction(0)
        d = space.hypothesis_gap(p, key, classes[i], vs[i], vs[i - 1], vF)
        slack = c.number(Fraction(0), space.slack_max, SLACK_DEN, f"{tag} slack[{i}]", space.slacks(p))
        xs.append(xs[-1] - max(d, floor) - slack)
        notes.append(f"lane {lane} {tag}{i}: {key}, D = {d}")
    return [VehicleSpec(classes[i], xs[i], vs[i], lane) for i in range(len(classes))]


def _lane_rhs(space: SpaceTerms, p: Params, cid: str, **args: Fraction) -> Fraction:
    """A lane-change condition's right-hand side (``lanechange``: from ``Protocol.condition_rhs``) [m]."""
    return _rhs(space.protocol, space.interp, p, cid, **args)


def draw_multilane(space: SpaceTerms, c: Chooser, p: Params, kind: str) -> Case:
    """One multi-lane scenario of *kind* (``terms.MULTI_LANE_KINDS``)."""
    v_top = min(p.iv.v_max, p.hv.v_max)
    speeds = space.speeds(p)
    same = c.bias(("same", "free"), "speed pattern", ("free",)) == "same"
    v0 = c.number(Fraction(0), v_top, SPEED_DEN, "v", speeds)

    def speed(label: str) -> Fraction:
        return v0 if same else c.number(Fraction(0), v_top, SPEED_DEN, label, speeds)

    notes: list[str] = []
    request = [Fraction(0), Fraction(1), Fraction(10), Fraction(50)]
    vehicles: list[VehicleSpec] = []
    if kind == "ml-hv-light":
        # lane 1: [leader?] subject IV [follower?]; lane 0: the HV that turns its light on (-> lane 1)
        col1, k_s = _subject_column(space, c, p, 1, speed, notes)
        subj = col1[k_s]
        v_h = speed("v_hv")
        yield_d = space.hypothesis_gap(p, "multi.iv.yield", "iv", subj.v, v_h, Fraction(0))
        off = c.number(Fraction(-20), Fraction(80), 100, "offset",
                       [Fraction(0), Fraction(1, 100), Fraction(1), yield_d / 2, yield_d, yield_d + 1])
        at = int(c.number(Fraction(0), Fraction(space.max_steps // 2), 1, "request_at", request))
        hv = VehicleSpec("hv", subj.x + off, v_h, 0, 1, at)
        behind = c.choice((None, "iv", "hv"), "hv follower class")
        col0 = [hv]
        if behind is not None:
            col0 = _column(space, c, p, 0, ["hv", behind], [v_h, speed("v0[1]")], hv.x, "l0-", notes)
            col0[0] = hv
        vehicles = col1 + col0
        notes.append(f"HV at offset {off} m ahead of the IV in lane 1 (yield distance {yield_d} m), light on at "
                     f"slot {at}")
    elif kind == "ml-iv-change":
        # lane 0: [leader?] subject IV (-> lane 1) [follower?]; lane 1: vehicle A ahead, B behind A
        col0, k_s = _subject_column(space, c, p, 0, speed, notes)
        subj = col0[k_s]
        cls1 = [c.choice(("iv", "hv"), "class A"), c.choice(("iv", "hv"), "class B")]
        vs1 = [speed("vA"), speed("vB")]
        d_i = _lane_rhs(space, p, "iv.i", v=subj.v, vL=vs1[0])
        off = c.number(Fraction(-30), Fraction(120), 100, "offset", [d_i, d_i + Fraction(1, 1000), Fraction(0)])
        col1 = _column(space, c, p, 1, cls1, vs1, subj.x + off, "l1-", notes)
        at = int(c.number(Fraction(0), Fraction(space.max_steps // 2), 1, "request_at", request))
        col0[k_s] = VehicleSpec("iv", subj.x, subj.v, 0, 1, at)
        vehicles = col0 + col1
        notes.append(f"IV requests lane 1 at slot {at}; A at offset {off} m (condition (i) boundary {d_i} m)")
    else:  # ml-fig5: three lanes of two; the front vehicles request 1 -> 0, 0 -> 1, -1 -> 0
        for lane, target in ((1, 0), (0, 1), (-1, 0)):
            cls = [c.choice(("iv", "hv"), f"class{lane}[{i}]") for i in range(2)]
            vs = [speed(f"v{lane}[{i}]") for i in range(2)]
            shift = Fraction(0) if lane == 0 else c.number(Fraction(-40), Fraction(40), 100, f"shift{lane}",
                                                          [Fraction(0), Fraction(17), Fraction(-17)])
            col = _column(space, c, p, lane, cls, vs, Fraction(17) + shift, f"l{lane}-", notes)
            at = int(c.number(Fraction(0), Fraction(space.max_steps // 2), 1, f"request_at{lane}", request))
            col[0] = replace(col[0], target_lane=target, request_at=at)
            vehicles.extend(col)
    # shift so that every x >= 0 (cosmetic), then behaviours
    low = min(v.x for v in vehicles)
    vehicles = [replace(v, x=v.x - low) for v in vehicles]
    leader: dict[int, tuple[Segment, ...]] = {}
    for lane in sorted({v.lane for v in vehicles}, reverse=True):
        front = max((v for v in vehicles if v.lane == lane), key=lambda v: v.x)
        segs = leader_segments(space, c, p, front.cls, front.v, p.vehicle(front.cls).a_min)
        if segs:
            leader[lane] = segs
    hv_actions: dict[int, tuple[Segment, ...]] = {}
    for i, v in enumerate(vehicles):
        if v.cls == "hv":
            segs = hv_behaviour(space, c, p, i)
            if segs:
                hv_actions[i] = segs
    choice = c.choice(space.iv_choices, "iv_choice")
    steps = int(c.number(Fraction(50), Fraction(max(50, space.max_steps)), 1, "steps",
                         [Fraction(space.max_steps), Fraction(300), Fraction(150)]))
    sc = Scenario(f"hunt-{kind}", tuple(vehicles), steps, leader, hv_actions, choice)
    return Case(kind, p, sc, tuple(notes))

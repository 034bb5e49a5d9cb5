"""What the vehicles do during a drawn scenario: the front vehicle's segments and the HVs' behaviours.

The front vehicle of a lane drives 1-4 piecewise-constant segments of admissible accelerations (or one of
the hunter's constructions: brake to rest, hard brake, accelerate then brake, stop-and-go, hold); an HV
drives nominally (the simulator's HV rule), closes in at a_max, or drives 1-3 free segments (clipped
into the HV rule by the simulator).
"""

from __future__ import annotations

import math
from fractions import Fraction

from ..params import Params
from ..sim.api import Segment
from .choosers import Chooser
from .terms import ACCEL_DEN, LEADER_PATTERNS, SLOT_COUNTS, SpaceTerms


def leader_segments(space: SpaceTerms, c: Chooser, p: Params, cls: str, v0: Fraction,
                    limit: Fraction) -> tuple[Segment, ...]:
    """The front vehicle's segments: class *cls*, speed *v0* [m/s], braking no harder than *limit* [m/s^2]
    (``SpaceTerms.front_brake_limit``); () means it keeps its speed."""
    acc: list[Fraction] = []
    for a in space.accels(p, cls):
        a = max(a, limit)
        if a not in acc:
            acc.append(a)
    a_min, a_max = limit, p.vehicle(cls).a_max
    pattern = c.bias(LEADER_PATTERNS, "leader pattern", ("free",))
    if pattern == "hold":
        return ()
    if pattern == "hard-brake":
        return (Segment(c.choice(acc[:3], "brake accel"), c.choice(SLOT_COUNTS, "brake slots")),)
    if pattern == "brake-to-rest":  # a_min here is the front vehicle's braking limit
        slots = math.ceil(v0 / (-a_min * p.h)) if v0 > 0 else 1
        return (Segment(a_min, max(1, slots + c.choice((0, 1, 10), "extra slots"))),)
    if pattern == "accel-then-brake":
        return (Segment(c.choice((a_max, a_max / 2), "accel"), c.choice(SLOT_COUNTS, "accel slots")),
                Segment(c.choice(acc[:3], "brake accel"), c.choice(SLOT_COUNTS, "brake slots")))
    if pattern == "stop-and-go":
        return (Segment(a_min, c.choice(SLOT_COUNTS, "brake slots")),
                Segment(c.choice((a_max, a_max / 2), "accel"), c.choice(SLOT_COUNTS, "go slots")),
                Segment(a_min, c.choice(SLOT_COUNTS, "brake again slots")))
    n = c.integer(1, 4, "segments")
    return tuple(Segment(c.number(a_min, a_max, ACCEL_DEN, f"accel[{j}]", acc), slot_count(space, c, f"slots[{j}]"))
                 for j in range(n))


def slot_count(space: SpaceTerms, c: Chooser, label: str) -> int:
    """A number of slots in 1..max_steps (the hunter prefers SLOT_COUNTS)."""
    return int(c.number(Fraction(1), Fraction(space.max_steps), 1, label, [Fraction(k) for k in SLOT_COUNTS]))


def hv_behaviour(space: SpaceTerms, c: Chooser, p: Params, i: int) -> tuple[Segment, ...]:
    """HV *i*'s commanded segments (() = the nominal driver)."""
    mode = c.bias(("nominal", "close-in", "free"), f"hv[{i}] behaviour", ("nominal", "free"))
    if mode == "nominal":
        return ()
    if mode == "close-in":
        return (Segment(p.hv.a_max, space.max_steps),)
    acc = space.accels(p, "hv")
    n = c.integer(1, 3, f"hv[{i}] segments")
    return tuple(Segment(c.number(p.hv.a_min, p.hv.a_max, ACCEL_DEN, f"hv[{i}] accel[{j}]", acc),
                         slot_count(space, c, f"hv[{i}] slots[{j}]")) for j in range(n))

"""The simulated world: vehicles, lanes, leaders and followers, platoons (Sections II and III).

Lanes are numbered as in the paper (1, 0, -1); a vehicle's position x [m] is along the road, its
speed v [m/s] is the speed during the previous slot (the paper's v_{t-h}). This module only
answers neighbourhood questions; the stepping loop is ``engine``.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from ..errors import ProvesafeError
from .api import Scenario, Segment

LANES = (1, 0, -1)


class InvalidScenario(ProvesafeError):
    """A scenario that cannot be simulated (names the field and value)."""

    kind = "scenario"


@dataclass(frozen=True)
class Neighbours:
    """Per vehicle index: its leader and follower in the same lane (None: nobody), in lane order."""

    leader: tuple[int | None, ...]
    follower: tuple[int | None, ...]
    order: dict[int, tuple[int, ...]]  # lane -> vehicle indices, front first


def neighbours(x: Sequence[Any], lane: Sequence[int], members: Sequence[int] | None = None) -> Neighbours:
    """Leaders/followers by position within each lane (ties broken by index: lower index is ahead)."""
    n = len(x)
    idx = range(n) if members is None else members
    order: dict[int, list[int]] = {}
    for i in idx:
        order.setdefault(int(lane[i]), []).append(i)
    leader: list[int | None] = [None] * n
    follower: list[int | None] = [None] * n
    frozen: dict[int, tuple[int, ...]] = {}
    for ln, vs in order.items():
        vs.sort(key=lambda i: (-x[i], i))
        frozen[ln] = tuple(vs)
        for a, b in itertools.pairwise(vs):
            leader[b] = a
            follower[a] = b
    return Neighbours(tuple(leader), tuple(follower), frozen)


def platoon_flags(classes: Sequence[str], platoon: Sequence[str | None], nb: Neighbours) -> list[dict[str, Any]]:
    """Per vehicle: ``member`` (its leader is in the same platoon), ``head`` and ``hv_behind`` (it is a
    non-tail member or head of a platoon whose tail is followed by an HV)."""
    n = len(classes)
    out: list[dict[str, Any]] = [{"member": False, "head": False, "hv_behind": False} for _ in range(n)]
    for i in range(n):
        p = platoon[i]
        if p is None or classes[i] != "iv":
            continue
        j = nb.leader[i]
        member = j is not None and platoon[j] == p and classes[j] == "iv"
        out[i]["member"] = member
        out[i]["head"] = not member
        # walk to the tail of this platoon
        k = i
        while True:
            f = nb.follower[k]
            if f is None or platoon[f] != p or classes[f] != "iv":
                break
            k = f
        tail_follower = nb.follower[k]
        out[i]["hv_behind"] = k != i and tail_follower is not None and classes[tail_follower] == "hv"
    return out


def accel_at(segments: Sequence[Segment], step: int) -> Fraction | None:
    """The commanded acceleration of a segment list at *step* (None after the last segment) [m/s^2]."""
    t = 0
    for seg in segments:
        if step < t + seg.slots:
            return Fraction(seg.accel)
        t += seg.slots
    return None


def validate(scenario: Scenario) -> None:
    """Raise InvalidScenario for a scenario the simulator cannot run."""
    if not scenario.vehicles:
        raise InvalidScenario("needs at least one vehicle", source=scenario.name, field="vehicles", value=0)
    if scenario.steps < 0:
        raise InvalidScenario("must be >= 0", source=scenario.name, field="steps", value=scenario.steps)
    for i, spec in enumerate(scenario.vehicles):
        if spec.cls not in ("iv", "hv"):
            raise InvalidScenario("must be 'iv' or 'hv'", source=scenario.name, field=f"vehicles[{i}].cls",
                                  value=spec.cls)
        if spec.lane not in LANES:
            raise InvalidScenario("must be one of the lanes 1, 0, -1", source=scenario.name,
                                  field=f"vehicles[{i}].lane", value=spec.lane)
        if spec.v < 0:
            raise InvalidScenario("a speed must be >= 0 (m/s)", source=scenario.name, field=f"vehicles[{i}].v",
                                  value=str(spec.v))
    if scenario.iv_choice not in ("optimal", "brake", "max-feasible", "min-feasible"):
        raise InvalidScenario("must be optimal, brake, max-feasible or min-feasible", source=scenario.name,
                              field="iv_choice", value=scenario.iv_choice)
    if scenario.objective not in ("follow", "join", "maintain", "split"):
        raise InvalidScenario("must be follow, join, maintain or split", source=scenario.name, field="objective",
                              value=scenario.objective)
    for key in scenario.hv_actions:
        if not 0 <= key < len(scenario.vehicles) or scenario.vehicles[key].cls != "hv":
            raise InvalidScenario("names a vehicle that is not an HV", source=scenario.name,
                                  field="hv_actions", value=key)

"""A lane of any number of vehicles as its adjacent pairs (Theorems 1-2 for N vehicles, issue #13).

A vehicle's rule-table row depends only on its own class, its leader's and follower's classes and its platoon flag
(a non-tail member of a platoon followed by an HV, reading ``platoon.hv-behind``): ``Protocol.rule_key``. How hard
a vehicle may brake is its row's ``a``: an IV's speeds under MPC (5) satisfy v' >= v + a h with its row's a, an
HV's with a^h_min (the HV row's a; eqs. (3)-(4)); the front vehicle is read as if it had a leader (its row's a,
the assumption ``front-brakes-per-row``). So a follower keeping row r behind a leader keeping row r' sees a leader
braking at most with a(r'): a *pair type* (r, r'). Pair types are finitely many and each occurs with its leader
at the front of a lane of at most ``MAX_LANE`` vehicles (a type depends on the classes of the leader, the vehicle
and its follower and on the platoon flags, which dropping the vehicles ahead of the leader does not change): they
are enumerated here from ``Protocol.rule_key``; the engines decide each type's one-slot premises.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from dataclasses import dataclass

from ..interpretations import Interpretation
from ..protocol import Protocol

MAX_LANE = 6
"""Lanes of up to this many vehicles are enumerated to find every pair type (see the module docstring)."""

Lane = tuple[tuple[str, int | None], ...]
"""Front first: (class ``iv``/``hv``, platoon number or None) per vehicle."""


def _compositions(n: int) -> Iterator[tuple[int, ...]]:
    """Every way to cut n consecutive IVs into consecutive groups (a group of >= 2 is a platoon)."""
    for cuts in itertools.product((False, True), repeat=n - 1):
        sizes, cur = [], 1
        for c in cuts:
            if c:
                sizes.append(cur)
                cur = 1
            else:
                cur += 1
        sizes.append(cur)
        yield tuple(sizes)


def lanes(max_len: int = MAX_LANE) -> Iterator[Lane]:
    """Every lane of 2..max_len vehicles: every class sequence, with every platoon structure of its IV runs."""
    for n in range(2, max_len + 1):
        for classes in itertools.product(("iv", "hv"), repeat=n):
            runs: list[list[int]] = []
            for i, c in enumerate(classes):
                if c == "iv" and runs and runs[-1][-1] == i - 1:
                    runs[-1].append(i)
                elif c == "iv":
                    runs.append([i])
            for comp in itertools.product(*(list(_compositions(len(r))) for r in runs)):
                plat: list[int | None] = [None] * n
                pid = 0
                for run, sizes in zip(runs, comp, strict=True):
                    k = 0
                    for s in sizes:
                        if s >= 2:
                            for idx in run[k:k + s]:
                                plat[idx] = pid
                            pid += 1
                        k += s
                yield tuple(zip(classes, plat, strict=True))


def hv_behind_flags(lane: Lane) -> list[bool]:
    """Per vehicle (front first): a non-tail member of a platoon whose tail is followed by an HV."""
    out = []
    for i, (c, p) in enumerate(lane):
        if c != "iv" or p is None:
            out.append(False)
            continue
        k = i
        while k + 1 < len(lane) and lane[k + 1] == ("iv", p):
            k += 1
        out.append(k != i and k + 1 < len(lane) and lane[k + 1][0] == "hv")
    return out


def rule_keys(protocol: Protocol, interp: Interpretation, lane: Lane) -> list[str]:
    """The rule-table row of every vehicle of *lane* (the front one's as if it had a leader), ``Protocol.rule_key``."""
    flags = hv_behind_flags(lane)
    out = []
    for i, (c, _) in enumerate(lane):
        leader = lane[i - 1][0] if i > 0 else None
        follower = lane[i + 1][0] if i + 1 < len(lane) else None
        out.append(protocol.rule_key("single", c, leader, follower, interp, platoon_with_hv_behind=flags[i]))
    return out


@dataclass(frozen=True)
class PairType:
    """A follower keeping row ``rule`` behind a leader keeping row ``leader_rule``."""

    rule: str
    leader_rule: str


def leader_brake(protocol: Protocol, pair: PairType) -> str:
    """How hard the leader of *pair* may brake (``a_i`` / ``a_h``): its row's a (an HV's row: a^h_min)."""
    return protocol.rule(pair.leader_rule).a


def pair_types(protocol: Protocol, interp: Interpretation, max_len: int = MAX_LANE) -> dict[PairType, Lane]:
    """Every pair type of every lane, each with the shortest lane where it occurs with its leader at the front."""
    out: dict[PairType, Lane] = {}
    for lane in lanes(max_len):
        keys = rule_keys(protocol, interp, lane)
        for i in range(1, len(lane)):
            pt = PairType(keys[i], keys[i - 1])
            sub = lane[i - 1:]
            if rule_keys(protocol, interp, sub)[:2] != [keys[i - 1], keys[i]]:
                continue  # dropping the vehicles ahead changed a row (cannot happen with the paper's table)
            if pt not in out or len(sub) < len(out[pt]):
                out[pt] = sub
    return out

"""The terms the scenario space is made of: kinds, bounds and grids, value sets, the rule table.

``SpaceTerms`` holds what every drawing module reads (``single_lane``, ``multilane_kinds``, ``behaviours``):
the protocol, params and reading, the bounds of the space, the special values the hunter prefers, and
the rule-table distances (the theorems' initial conditions) evaluated exactly. ``space.ScenarioSpace``
adds the drawing.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import sympy as sp

from ..claims import initial_distance, safety
from ..compile import exact_function, to_fraction
from ..errors import UnknownName, did_you_mean
from ..interpretations import Interpretation
from ..params import Params
from ..protocol import Protocol
from ..sim.api import Scenario

SINGLE_LANE_KINDS = ("pair", "hv-follower", "iv-hv", "platoon-hv", "chain")
"""Scenario kinds: ``pair`` (IV behind an IV or HV leader), ``hv-follower`` (HV behind a leader),
``iv-hv`` (leader, IV, HV behind: Theorem 2 (ii)), ``platoon-hv`` (leader, a two-IV platoon, HV
behind), ``chain`` (three to four vehicles of any classes)."""
MULTI_LANE_KINDS = ("ml-hv-light", "ml-iv-change", "ml-fig5")
"""Multi-lane kinds (Section III, run on ``provesafe.sim.multilane``): ``ml-hv-light`` (an HV turns its
light on -- requests a lane change -- next to an IV in the target lane, at a drawn offset and slot),
``ml-iv-change`` (an IV requests a lane change into a lane with a vehicle pair, offsets drawn at and
around condition (i)'s boundary), ``ml-fig5`` (the Fig. 5 layout: three lanes of two vehicles, classes,
speeds, gaps and request slots drawn)."""
KINDS = SINGLE_LANE_KINDS + MULTI_LANE_KINDS
DEFAULT_KINDS = SINGLE_LANE_KINDS
"""What a hunt searches unless told otherwise (multi-lane runs are ~100x slower: ask for them by name)."""
IV_CHOICES = ("brake", "max-feasible", "min-feasible", "optimal")
LEADER_PATTERNS = ("brake-to-rest", "hard-brake", "accel-then-brake", "stop-and-go", "hold", "free")
SLOT_COUNTS = (1, 2, 3, 5, 10, 20, 50, 100, 200)
DEFAULT_MAX_STEPS = 400
SLACK_MAX = Fraction(20)
"""[m] The largest gap - hypothesis distance drawn (the theorems allow any larger gap; a stated bound)."""
SPEED_DEN = 100
"""Speeds are drawn on the grid 1/100 m/s of [0, v_max]."""
SLACK_DEN = 1000
"""Slacks are drawn on the grid 1/1000 m of [0, SLACK_MAX] (the hunter also tries 0 and 10^-6 m)."""
ACCEL_DEN = 4
"""Accelerations are drawn on the grid 1/4 m/s^2 of the admissible range (plus the protocol's values)."""


@dataclass(frozen=True)
class Case:
    """One drawn scenario with the params it runs under and its kind."""

    kind: str
    params: Params
    scenario: Scenario
    notes: tuple[str, ...] = ()


def _rule_evaluator(protocol: Protocol, key: str, interp: Interpretation, params: Params,
                    cls: str) -> Callable[..., Any]:
    expr = initial_distance(protocol, key, interp).xreplace(params.subs(cls))
    return exact_function(expr, ["v", "vL", "vF"])


def _upper_fraction(value: Any) -> Fraction:
    """An exact rational >= value (value exact already, or an irrational sympy number)."""
    try:
        return to_fraction(value)
    except TypeError:
        num = sp.N(value, 30)
        return Fraction(math.ceil(Fraction(str(num)) * 10**12), 10**12) + Fraction(1, 10**12)


@dataclass
class SpaceTerms:
    """The terms of the scenario space for one protocol, interpretation and list of params: its bounds,
    value sets and rule table, evaluated exactly (``space.ScenarioSpace`` draws from them).

    kinds: scenario kinds (SINGLE_LANE_KINDS); max_steps: cap on the slots of a scenario (keep runs
    short so many run); iv_choices: the IVs' choices among feasible MPC solutions.
    """

    protocol: Protocol
    params: tuple[Params, ...]
    interp: Interpretation
    kinds: tuple[str, ...] = DEFAULT_KINDS
    max_steps: int = DEFAULT_MAX_STEPS
    iv_choices: tuple[str, ...] = IV_CHOICES
    slack_max: Fraction = SLACK_MAX
    _values: dict[Any, Any] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        unknown = [k for k in self.kinds if k not in KINDS]
        if unknown:
            raise UnknownName(f"{unknown[0]!r} is not a scenario kind", field="scenario_kinds", value=unknown[0],
                              hint=did_you_mean(unknown[0], list(KINDS)))
        bad = [c for c in self.iv_choices if c not in IV_CHOICES]
        if bad or not self.iv_choices:
            name = bad[0] if bad else ""
            raise UnknownName(f"{name!r} is not an IV choice", field="iv_choices", value=name,
                              hint=did_you_mean(name, list(IV_CHOICES)))

    # -- value sets (exact) -----------------------------------------------------------------------
    def speeds(self, p: Params) -> list[Fraction]:
        """Meaningful speeds [m/s], a cruising speed first: 20, 10, 5, 30, v_max, 2, 1, 1/2, 1/10, a few
        slots of braking (|a| h), 0. The first option is what shrinking moves towards."""
        v_max = min(p.iv.v_max, p.hv.v_max)
        cands = [Fraction(20), Fraction(10), Fraction(5), Fraction(30), v_max, Fraction(2), Fraction(1),
                 Fraction(1, 2), Fraction(1, 10), -p.a_i * p.h, -p.a_h * p.h, -p.a_i * p.h / 2, Fraction(0)]
        out: list[Fraction] = []
        for c in cands:
            if 0 <= c <= v_max and c not in out:
                out.append(c)
        return out

    def slacks(self, p: Params) -> list[Fraction]:
        """Slack added to the hypothesis distance [m]: at the boundary, or just inside it."""
        return [Fraction(0), Fraction(1, 10**6), Fraction(1, 1000), Fraction(1, 100), Fraction(1, 10)]

    def accels(self, p: Params, cls: str) -> list[Fraction]:
        """Commanded accelerations [m/s^2]: the class's a_min, the other class's, 0, a_max, fractions."""
        vc = p.vehicle(cls)
        cands = [vc.a_min, p.a_i, p.a_h, Fraction(0), vc.a_max, vc.a_min / 2, vc.a_max / 2, Fraction(-1)]
        out: list[Fraction] = []
        for c in cands:
            if c not in out:
                out.append(c)
        return out

    def collision_threshold(self, p: Params) -> Fraction:
        """The collision threshold [m] of the ``safe`` reading (``claims.safety.collision``): the gap at
        (or, for ``min-gap``, below) which the collision property is violated."""
        return safety.collision(self.interp, p).threshold

    # -- rule table -------------------------------------------------------------------------------
    def rule_key(self, classes: Sequence[str], i: int, platoons: Sequence[str | None]) -> str:
        own = classes[i]
        leader = classes[i - 1] if i > 0 else None
        follower = classes[i + 1] if i + 1 < len(classes) else None
        in_platoon = platoons[i] is not None
        hv_behind = False
        if in_platoon:
            j = i
            while j + 1 < len(classes) and platoons[j + 1] == platoons[i]:
                j += 1
            hv_behind = j != i and j + 1 < len(classes) and classes[j + 1] == "hv"
        return self.protocol.rule_key("single", own, leader, follower, self.interp, platoon_with_hv_behind=hv_behind)

    def hypothesis_gap(self, p: Params, key: str, cls: str, v: Fraction, vL: Fraction, vF: Fraction) -> Fraction:
        """The distance [m] the rule *key* asks for (Theorem 1/2 initial condition), exact."""
        ck = (key, cls, p)  # by content: Params is a frozen dataclass
        fn = self._values.get(ck)
        if fn is None:
            fn = self._values[ck] = _rule_evaluator(self.protocol, key, self.interp, p, cls)
        cached = (ck, v, vL, vF)
        d = self._values.get(cached)
        if d is None:
            d = self._values[cached] = _upper_fraction(fn(v, vL, vF))
        return d  # type: ignore[no-any-return]

    def front_brake_limit(self, p: Params, classes: Sequence[str], platoons: Sequence[str | None]) -> Fraction:
        """The hardest braking [m/s^2] the protocol lets the front vehicle use: an HV its class's a_min;
        an IV the deceleration of its rule-table row (a^h_min when followed by an HV, Theorem 2 (ii))."""
        if classes[0] == "hv":
            return p.hv.a_min
        key = self.rule_key(classes, 0, platoons)
        return max(p.iv.a_min, p.decel(self.protocol.rule(key).a))

"""The hunter's scenario space, built from the Protocol and the Params.

One definition of the space serves two samplers: Hypothesis (``scenarios`` / ``HypothesisChooser``,
which shrinks towards the first option of every choice) and uniform random search
(``RandomChooser``, the baseline of ``random_search``). Every choice is over a small set of
meaningful exact values, so counterexamples shrink to readable scenarios:

* initial conditions AT or just inside the theorem's hypothesis (Theorems 1-2): each gap is the
  distance the rule table asks for, ``claims.initial_distance`` with the params substituted, plus a
  slack from {0, tiny rationals};
* the front vehicle's behaviour as piecewise-constant acceleration segments (hard-brake runs,
  braking to rest, brake after accelerating, stop-and-go, free lists), accelerations among the
  a_min of each class, 0, a_max and fractions of them;
* HV behaviour: the nominal driver or an adversary commanding any action (clipped into its rule);
* the IV's choice among feasible MPC solutions (``brake``, ``max-feasible``, ``min-feasible``,
  ``optimal``): the theorems claim safety for any feasible solution;
* single-lane chains: IV or HV behind a leader, an IV followed by an HV (Theorem 2 (ii)), a
  platoon followed by an HV, and mixed chains.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, TypeVar

import sympy as sp

from ..claims import initial_distance
from ..compile import exact_function, to_fraction
from ..interpretations import Interpretation
from ..params import Params
from ..protocol import Protocol
from ..sim.api import Scenario, Segment, VehicleSpec

T = TypeVar("T")

SINGLE_LANE_KINDS = ("pair", "hv-follower", "iv-hv", "platoon-hv", "chain")
"""Scenario kinds: ``pair`` (IV behind an IV or HV leader), ``hv-follower`` (HV behind a leader),
``iv-hv`` (leader, IV, HV behind: Theorem 2 (ii)), ``platoon-hv`` (leader, a two-IV platoon, HV
behind), ``chain`` (three to four vehicles of any classes)."""
KINDS = SINGLE_LANE_KINDS
IV_CHOICES = ("brake", "max-feasible", "min-feasible", "optimal")
LEADER_PATTERNS = ("brake-to-rest", "hard-brake", "accel-then-brake", "stop-and-go", "hold", "free")
SLOT_COUNTS = (1, 2, 3, 5, 10, 20, 50, 100, 200)
DEFAULT_MAX_STEPS = 400


class Chooser:
    """Makes the choices that build one scenario (``choice`` among options, first = simplest)."""

    def choice(self, options: Sequence[T], label: str) -> T:  # pragma: no cover - interface
        raise NotImplementedError

    def integer(self, lo: int, hi: int, label: str) -> int:  # pragma: no cover - interface
        raise NotImplementedError


class RandomChooser(Chooser):
    """Uniform choices from a seeded ``random.Random`` (the random-search baseline)."""

    def __init__(self, rng: random.Random) -> None:
        self.rng = rng

    def choice(self, options: Sequence[T], label: str) -> T:
        return options[self.rng.randrange(len(options))]

    def integer(self, lo: int, hi: int, label: str) -> int:
        return self.rng.randint(lo, hi)


class HypothesisChooser(Chooser):
    """Choices drawn through Hypothesis' ``st.data()`` (so they shrink towards the first option)."""

    def __init__(self, data: Any) -> None:
        self.data = data

    def choice(self, options: Sequence[T], label: str) -> T:
        from hypothesis import strategies as st

        return self.data.draw(st.sampled_from(list(options)), label=label)  # type: ignore[no-any-return]

    def integer(self, lo: int, hi: int, label: str) -> int:
        from hypothesis import strategies as st

        return self.data.draw(st.integers(lo, hi), label=label)  # type: ignore[no-any-return]


@dataclass(frozen=True)
class Case:
    """One drawn scenario with the params it runs under and its kind."""

    kind: str
    params: Params
    scenario: Scenario
    notes: tuple[str, ...] = ()


def _frac(x: Any) -> Fraction:
    return Fraction(x)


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
class ScenarioSpace:
    """Everything the hunter may draw for one protocol, interpretation and list of params.

    kinds: scenario kinds (SINGLE_LANE_KINDS); max_steps: cap on the slots of a scenario (keep runs
    short so many run); iv_choices: the IVs' choices among feasible MPC solutions.
    """

    protocol: Protocol
    params: tuple[Params, ...]
    interp: Interpretation
    kinds: tuple[str, ...] = KINDS
    max_steps: int = DEFAULT_MAX_STEPS
    iv_choices: tuple[str, ...] = IV_CHOICES
    _values: dict[Any, Any] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        unknown = [k for k in self.kinds if k not in KINDS]
        if unknown:
            from ..errors import UnknownName, did_you_mean

            raise UnknownName(f"{unknown[0]!r} is not a scenario kind", field="scenario_kinds", value=unknown[0],
                              hint=did_you_mean(unknown[0], list(KINDS)))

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
        """The gap [m] at or below which two vehicles touch under the ``safe`` reading."""
        if self.interp.get("safe") == "length" and p.vehicle_length is not None:
            return p.vehicle_length
        return Fraction(0)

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
        ck = (key, cls, id(p))
        fn = self._values.get(ck)
        if fn is None:
            fn = self._values[ck] = _rule_evaluator(self.protocol, key, self.interp, p, cls)
        cached = (ck, v, vL, vF)
        d = self._values.get(cached)
        if d is None:
            d = self._values[cached] = _upper_fraction(fn(v, vL, vF))
        return d  # type: ignore[no-any-return]

    # -- drawing ----------------------------------------------------------------------------------
    def draw(self, c: Chooser) -> Case:
        """One scenario: kind, classes, speeds, gaps at the hypothesis boundary, behaviours."""
        p = c.choice(self.params, "params") if len(self.params) > 1 else self.params[0]
        kind = c.choice(self.kinds, "kind")
        classes, platoons = self._classes(c, kind)
        speeds = self.speeds(p)
        if c.choice(("same", "free"), "speed pattern") == "same":
            vs = [c.choice(speeds, "v")] * len(classes)
        else:
            vs = [c.choice(speeds, f"v[{i}]") for i in range(len(classes))]
        notes = []
        gaps: list[Fraction] = []
        floor = self.collision_threshold(p) + Fraction(1, 100)
        for i in range(1, len(classes)):
            key = self.rule_key(classes, i, platoons)
            vF = vs[i + 1] if i + 1 < len(classes) else Fraction(0)
            d = self.hypothesis_gap(p, key, classes[i], vs[i], vs[i - 1], vF)
            slack = c.choice(self.slacks(p), f"slack[{i}]")
            gap = max(d, floor) + slack
            gaps.append(gap)
            notes.append(f"{i}: {key}, D = {d}")
        xs = [sum(gaps, Fraction(0))]
        for g in gaps:
            xs.append(xs[-1] - g)
        vehicles = tuple(VehicleSpec(classes[i], xs[i], vs[i], 0, None, None, platoons[i]) for i in range(len(classes)))
        lead_segs = self._leader(c, p, classes[0], vs[0], self.front_brake_limit(p, classes, platoons))
        hv_actions: dict[int, tuple[Segment, ...]] = {}
        for i in range(1, len(classes)):
            if classes[i] == "hv":
                segs = self._hv_behaviour(c, p, i)
                if segs:
                    hv_actions[i] = segs
        choice = c.choice(self.iv_choices, "iv_choice")
        used = sum(s.slots for s in lead_segs)
        tail = c.choice((p.horizon, 0, 1, 5, 50), "tail")
        steps = max(1, min(self.max_steps, used + tail))
        if not lead_segs:
            steps = max(1, min(self.max_steps, c.choice(SLOT_COUNTS, "steps")))
        sc = Scenario(f"hunt-{kind}", vehicles, steps, {0: lead_segs} if lead_segs else {}, hv_actions, choice)
        return Case(kind, p, sc, tuple(notes))

    def _classes(self, c: Chooser, kind: str) -> tuple[list[str], list[str | None]]:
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

    def front_brake_limit(self, p: Params, classes: Sequence[str], platoons: Sequence[str | None]) -> Fraction:
        """The hardest braking [m/s^2] the protocol lets the front vehicle use: an HV its class's a_min;
        an IV the deceleration of its rule-table row (a^h_min when followed by an HV, Theorem 2 (ii))."""
        if classes[0] == "hv":
            return p.hv.a_min
        key = self.rule_key(classes, 0, platoons)
        a = self.protocol.rule(key).a
        return max(p.iv.a_min, p.a_i if a == "a_i" else p.a_h)

    def _leader(self, c: Chooser, p: Params, cls: str, v0: Fraction, limit: Fraction) -> tuple[Segment, ...]:
        acc: list[Fraction] = []
        for a in self.accels(p, cls):
            a = max(a, limit)
            if a not in acc:
                acc.append(a)
        a_min, a_max = limit, p.vehicle(cls).a_max
        pattern = c.choice(LEADER_PATTERNS, "leader pattern")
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
        return tuple(Segment(c.choice(acc, f"accel[{j}]"), c.choice(SLOT_COUNTS, f"slots[{j}]")) for j in range(n))

    def _hv_behaviour(self, c: Chooser, p: Params, i: int) -> tuple[Segment, ...]:
        mode = c.choice(("nominal", "close-in", "free"), f"hv[{i}] behaviour")
        if mode == "nominal":
            return ()
        if mode == "close-in":
            return (Segment(p.hv.a_max, self.max_steps),)
        acc = self.accels(p, "hv")
        n = c.integer(1, 3, f"hv[{i}] segments")
        return tuple(Segment(c.choice(acc, f"hv[{i}] accel[{j}]"), c.choice(SLOT_COUNTS, f"hv[{i}] slots[{j}]"))
                     for j in range(n))


def scenarios(space: ScenarioSpace) -> Any:
    """A Hypothesis strategy of ``Case`` over *space* (composite over the same choices)."""
    from hypothesis import strategies as st

    @st.composite
    def _cases(draw: Any) -> Case:
        return space.draw(_DrawChooser(draw))

    return _cases()


class _DrawChooser(Chooser):
    def __init__(self, draw: Any) -> None:
        self.draw = draw

    def choice(self, options: Sequence[T], label: str) -> T:
        from hypothesis import strategies as st

        return self.draw(st.sampled_from(list(options)))  # type: ignore[no-any-return]

    def integer(self, lo: int, hi: int, label: str) -> int:
        from hypothesis import strategies as st

        return self.draw(st.integers(lo, hi))  # type: ignore[no-any-return]

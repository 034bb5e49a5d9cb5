"""The hunter's scenario space, built from the Protocol and the Params.

One definition of the space serves two samplers: the hunter (``HypothesisChooser``, which shrinks
towards the first option of every choice, and ``ScriptedChooser`` for the corner examples) and
uniform random search (``RandomChooser``, the baseline of ``random_search``).

THE SPACE (what the theorems range over, with stated bounds):

* kinds: single-lane chains (``SINGLE_LANE_KINDS``) and multi-lane worlds (``MULTI_LANE_KINDS``);
* speeds: any value of the 1/100 m/s grid of [0, v_max];
* gaps: every follower's gap is the distance its rule-table row asks for (``claims.initial_distance``
  with the params substituted: the initial condition of Theorems 1-2, or of the multi-lane following
  protocol) plus a slack on the 1/1000 m grid of [0, ``SLACK_MAX``] = [0, 20 m];
* the front vehicle: 1-4 piecewise-constant segments, accelerations on the 1/4 m/s^2 grid of its
  admissible range (from the deceleration its row allows: a^h_min for a front IV followed by an HV,
  Theorem 2 (ii)), each 1..max_steps slots; or no segment (it keeps its speed);
* HVs: the nominal driver or 1-3 segments of any acceleration of [a^h_min, a_max] (clipped into the
  HV rule by the simulator); multi-lane: a lane-change request (turn light on) at a drawn slot;
* the IV's choice among feasible MPC solutions (``brake``, ``max-feasible``, ``min-feasible``,
  ``optimal``): the theorems claim safety for any feasible solution;
* the run length: the segments plus a tail of 0..max_steps slots, capped at max_steps.

Random search draws every dimension uniformly. The hunter draws the same dimensions from a mixture
(``HypothesisChooser.number``): half of its draws of a field prefer special values (``Chooser.number``'s
specials: gap exactly at the distance or 10^-6 m inside it, speeds v_max, 0, a few slots of braking,
cruise speeds) or values just inside a boundary, half are uniform on the field's grid, so the
interior of every range keeps about half the baseline's density. It also prefers constructions
inside the space (``Chooser.bias``: equal speeds, brake to rest at the hardest admissible
deceleration, accelerate then brake, stop-and-go, an HV closing in at a_max), and runs the protocol-derived ``corners``
first. Random search never sees those preferences, so it samples the space itself, not the
hunter's view of it.
"""

from __future__ import annotations

import math
import random
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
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


class Chooser:
    """Makes the choices that build one scenario.

    choice / integer / number: a dimension of the scenario space (the random baseline draws it
    uniformly); number(lo, hi, den, specials): a point of [lo, hi] on the grid 1/den, where the hunter
    may prefer the ``specials`` (boundary and corner values, all inside [lo, hi]) and the random
    baseline ignores them. bias(options, uniform): a construction the hunter may choose (e.g. "brake
    to rest") that is one particular way of filling dimensions the space has anyway; the random
    baseline always takes one of ``uniform`` (the generic construction), so it draws uniformly from
    the same space and never benefits from the hunter's constructions.
    """

    def choice(self, options: Sequence[T], label: str) -> T:  # pragma: no cover - interface
        raise NotImplementedError

    def integer(self, lo: int, hi: int, label: str) -> int:  # pragma: no cover - interface
        raise NotImplementedError

    def number(self, lo: Fraction, hi: Fraction, den: int, label: str,
               specials: Sequence[Fraction] = ()) -> Fraction:  # pragma: no cover - interface
        raise NotImplementedError

    def bias(self, options: Sequence[T], label: str, uniform: Sequence[T]) -> T:  # pragma: no cover
        raise NotImplementedError


def _grid(lo: Fraction, hi: Fraction, den: int) -> tuple[int, int]:
    return math.ceil(lo * den), math.floor(hi * den)


def _inside(specials: Sequence[Fraction], lo: Fraction, hi: Fraction) -> list[Fraction]:
    out: list[Fraction] = []
    for s in specials:
        if lo <= s <= hi and s not in out:
            out.append(s)
    return out


class RandomChooser(Chooser):
    """Uniform choices from a seeded ``random.Random`` (the random-search baseline)."""

    def __init__(self, rng: random.Random) -> None:
        self.rng = rng

    def choice(self, options: Sequence[T], label: str) -> T:
        return options[self.rng.randrange(len(options))]

    def integer(self, lo: int, hi: int, label: str) -> int:
        return self.rng.randint(lo, hi)

    def number(self, lo: Fraction, hi: Fraction, den: int, label: str,
               specials: Sequence[Fraction] = ()) -> Fraction:
        a, b = _grid(lo, hi, den)
        return Fraction(self.rng.randint(a, b), den) if a <= b else lo

    def bias(self, options: Sequence[T], label: str, uniform: Sequence[T]) -> T:
        return self.choice(uniform, label)


UNIFORM_RADIX = 256
"""Hypothesis draws an integer of [0, r) for r <= 256 (nearly) uniformly (its integer distribution is
uniform on [-256, 256], plus the bounds now and then); a wider uniform draw is made of such digits."""


def uniform_index(n: int) -> Any:
    """A Hypothesis strategy of an integer of [0, n), (nearly) uniform, that shrinks towards 0.

    Hypothesis' own ``st.integers(0, n - 1)`` is far from uniform for n > 256: most of its mass lies
    in [0, 256) (e.g. speeds below 2.56 m/s on the 1/100 m/s grid). Here the index is k digits of a
    radix b <= 256 (b^k >= n, b as small as possible), each digit drawn from ``st.integers(0, b - 1)``;
    a composition >= n is drawn again (twice at most, then folded modulo n), so every index has the
    same weight up to that rare fold and Hypothesis' own preference for the digits 0 and b - 1."""
    from hypothesis import strategies as st

    if n <= UNIFORM_RADIX:
        return st.integers(0, max(0, n - 1))
    k = 1
    while UNIFORM_RADIX**k < n:
        k += 1
    b = math.ceil(n ** (1 / k))
    while b**k < n:
        b += 1
    while (b - 1) ** k >= n:
        b -= 1
    digit = st.integers(0, b - 1)

    @st.composite
    def _index(draw: Any) -> int:
        value = 0
        for _ in range(3):
            value = 0
            for _ in range(k):
                value = value * b + draw(digit)
            if value < n:
                return value
        return value % n

    return _index()


class HypothesisChooser(Chooser):
    """Choices drawn through Hypothesis' ``st.data()`` (so they shrink towards the first option).

    number: a MIXTURE, chosen per field by a Hypothesis choice (so it shrinks towards the first):
    with probability 1/2 a boundary-biased draw -- one of the special values (boundary and corner
    values, shrinking towards the first) or Hypothesis' own integer draw on the grid (which favours
    offsets of a few grid steps from the lower end, and the two ends: a slack of a few mm, a short
    segment), half and half -- and with probability 1/2 a uniform draw on the grid
    (``uniform_index``: the random baseline's own distribution for that field).

    Why. Boundary-biased draws alone find bugs at boundaries and corners with few simulations but
    leave the interior of a range nearly empty: fewer than 1 in 100 of the leader speeds they drew
    lay in the 4 m/s band around 24.5 m/s (uniform draws: 1 in 10.5; measured over 2000 draws), so a
    bug that shows only while a speed is inside such a band was found later than by uniform random
    search, or not at all. Which kind of bug a protocol has is unknown beforehand, so each field gives
    the two kinds of draw equal weight: per field the hunter then draws any interior value about half
    as often as uniform search (measured: 4.5 % of leader speeds in that band) and any special value
    half as often as the boundary sampler did (p = 1/2 minimises the worse of the two slow-downs).
    Because the choice is made per field, a scenario can also combine an interior value in one field
    with boundary values in others (an interior speed with a zero slack), which neither sampler alone
    produces often. Nothing here depends on a protocol: the same mixture serves every numeric field of
    ``ScenarioSpace``.
    Shrinking moves a field to the boundary-biased draw, there to the specials, and otherwise towards
    smaller uniform digits (the lower end), so counterexamples stay readable."""

    def __init__(self, data: Any) -> None:
        self.data = data

    def choice(self, options: Sequence[T], label: str) -> T:
        from hypothesis import strategies as st

        return self.data.draw(st.sampled_from(list(options)), label=label)  # type: ignore[no-any-return]

    def integer(self, lo: int, hi: int, label: str) -> int:
        from hypothesis import strategies as st

        return self.data.draw(st.integers(lo, hi), label=label)  # type: ignore[no-any-return]

    def number(self, lo: Fraction, hi: Fraction, den: int, label: str,
               specials: Sequence[Fraction] = ()) -> Fraction:
        from hypothesis import strategies as st

        sp_ = _inside(specials, lo, hi)
        a, b = _grid(lo, hi, den)
        if a > b:
            return self.data.draw(st.sampled_from(sp_) if sp_ else st.just(lo), label=label)  # type: ignore[no-any-return]
        if self.data.draw(st.booleans(), label=f"{label}: uniform"):
            k = self.data.draw(uniform_index(b - a + 1), label=label)
            return Fraction(a + k, den)
        near = st.integers(a, b).map(lambda k: Fraction(k, den))
        strat = st.one_of(st.sampled_from(sp_), near) if sp_ else near
        return self.data.draw(strat, label=label)  # type: ignore[no-any-return]

    def bias(self, options: Sequence[T], label: str, uniform: Sequence[T]) -> T:
        return self.choice(options, label)


class ScriptedChooser(Chooser):
    """Answers from a script (label -> value); an unscripted choice takes its first option / first
    special. Builds the hunter's protocol-derived corner examples from the same ``draw``."""

    def __init__(self, script: dict[str, Any]) -> None:
        self.script = script

    def _get(self, label: str, default: Any) -> Any:
        for key in (label, re.sub(r"\[\d+\]", "", label)):
            if key in self.script:
                return self.script[key]
        return default

    def choice(self, options: Sequence[T], label: str) -> T:
        v = self._get(label, options[0])
        return v if v in options else options[0]  # type: ignore[no-any-return]

    def integer(self, lo: int, hi: int, label: str) -> int:
        return max(lo, min(hi, int(self._get(label, lo))))

    def number(self, lo: Fraction, hi: Fraction, den: int, label: str,
               specials: Sequence[Fraction] = ()) -> Fraction:
        sp_ = _inside(specials, lo, hi)
        v = Fraction(self._get(label, sp_[0] if sp_ else lo))
        return max(lo, min(hi, v))

    def bias(self, options: Sequence[T], label: str, uniform: Sequence[T]) -> T:
        return self.choice(options, label)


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
    kinds: tuple[str, ...] = DEFAULT_KINDS
    max_steps: int = DEFAULT_MAX_STEPS
    iv_choices: tuple[str, ...] = IV_CHOICES
    slack_max: Fraction = SLACK_MAX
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
        if kind in MULTI_LANE_KINDS:
            return self._draw_multilane(c, p, kind)
        classes, platoons = self._classes(c, kind)
        speeds = self.speeds(p)
        v_top = min(p.iv.v_max, p.hv.v_max)
        if c.bias(("same", "free"), "speed pattern", ("free",)) == "same":
            vs = [c.number(Fraction(0), v_top, SPEED_DEN, "v", speeds)] * len(classes)
        else:
            vs = [c.number(Fraction(0), v_top, SPEED_DEN, f"v[{i}]", speeds) for i in range(len(classes))]
        notes = []
        gaps: list[Fraction] = []
        floor = self.collision_threshold(p) + Fraction(1, 100)
        for i in range(1, len(classes)):
            key = self.rule_key(classes, i, platoons)
            vF = vs[i + 1] if i + 1 < len(classes) else Fraction(0)
            d = self.hypothesis_gap(p, key, classes[i], vs[i], vs[i - 1], vF)
            slack = c.number(Fraction(0), self.slack_max, SLACK_DEN, f"slack[{i}]", self.slacks(p))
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
        tail = int(c.number(Fraction(0), Fraction(self.max_steps), 1, "tail", [Fraction(t) for t in
                                                                            (p.horizon, 0, 1, 5, 50)]))
        steps = max(1, min(self.max_steps, used + tail))
        if not lead_segs:
            steps = max(1, min(self.max_steps, self._slots(c, "steps")))
        sc = Scenario(f"hunt-{kind}", vehicles, steps, {0: lead_segs} if lead_segs else {}, hv_actions, choice)
        return Case(kind, p, sc, tuple(notes))

    def corners(self) -> list[dict[str, Any]]:
        """The protocol-derived corner examples the hunter runs first, as scripts for ``ScriptedChooser``.

        Every gap exactly at the hypothesis distance (slack 0); the front vehicle braking at the hardest
        deceleration the protocol allows it (``front_brake_limit``) until it is at rest, or after
        accelerating at a_max; every IV taking the braking move (the feasible solution the theorems'
        proofs rest on), then the largest feasible first move of MPC (5) (the most aggressive solution
        the theorems cover); an HV follower accelerating as
        hard as its rule lets it. Speeds at the ends of [0, v_max]: all at v_max; followers at v_max
        behind a front vehicle at v_max/2 or at rest (the largest closing speeds first); all at v_max;
        followers at v_max/2 behind one at v_max. Nothing
        here looks at a particular variant's formulas beyond the Protocol's rule table and limits."""
        out: list[dict[str, Any]] = []
        p = self.params[0]
        top = min(p.iv.v_max, p.hv.v_max)
        speed_sets: list[dict[str, Any]] = [  # the largest closing speeds first
            {"speed pattern": "free", "v": top, "v[0]": top / 2},
            {"speed pattern": "free", "v": top, "v[0]": Fraction(0)},
            {"speed pattern": "same", "v": top},
            {"speed pattern": "free", "v": top / 2, "v[0]": top},
        ]
        leads: list[dict[str, Any]] = [
            {"leader pattern": "brake-to-rest", "extra slots": 10},
            {"leader pattern": "accel-then-brake", "accel slots": 50, "brake slots": 200},
        ]
        for choice in ("brake", "max-feasible"):
            if choice not in self.iv_choices:
                continue
            for lead in leads:
                for speeds in speed_sets:
                    for kind in self.kinds:
                        for cls in ("iv", "hv"):
                            out.append({"kind": kind, "leader class": cls, "slack": Fraction(0),
                                        "hv behaviour": "close-in", "iv_choice": choice, "tail": p.horizon,
                                        **speeds, **lead})
        return out

    # -- multi-lane worlds (Section III) ------------------------------------------------------------
    def _subject_column(self, c: Chooser, p: Params, lane: int, speed: Callable[[str], Fraction],
                        notes: list[str]) -> tuple[list[VehicleSpec], int]:
        """The subject IV's lane: an optional leader and follower (class drawn) around the IV, front at x = 0;
        returns the column and the subject's index in it."""
        lead = c.choice((None, "iv", "hv"), "leader class")
        back = c.choice((None, "iv", "hv"), "follower class")
        classes = [k for k in (lead, "iv", back) if k is not None]
        vs = [speed(f"v{lane}[{i}]") for i in range(len(classes))]
        return self._column(c, p, lane, classes, vs, Fraction(0), f"l{lane}-", notes), (1 if lead else 0)

    def _column(self, c: Chooser, p: Params, lane: int, classes: Sequence[str], vs: Sequence[Fraction],
                x_front: Fraction, tag: str, notes: list[str]) -> list[VehicleSpec]:
        """One lane's vehicles, front first, each at the multi-lane following distance of its row
        (``Protocol.rule_key('multi', ...)``: the initial condition of Theorems 3-4) plus a slack."""
        floor = self.collision_threshold(p) + Fraction(1, 100)
        xs = [x_front]
        for i in range(1, len(classes)):
            follower = classes[i + 1] if i + 1 < len(classes) else None
            key = self.protocol.rule_key("multi", classes[i], classes[i - 1], follower, self.interp)
            vF = vs[i + 1] if i + 1 < len(classes) else Fraction(0)
            d = self.hypothesis_gap(p, key, classes[i], vs[i], vs[i - 1], vF)
            slack = c.number(Fraction(0), self.slack_max, SLACK_DEN, f"{tag} slack[{i}]", self.slacks(p))
            xs.append(xs[-1] - max(d, floor) - slack)
            notes.append(f"lane {lane} {tag}{i}: {key}, D = {d}")
        return [VehicleSpec(classes[i], xs[i], vs[i], lane) for i in range(len(classes))]

    def _lane_rhs(self, p: Params, cid: str, **args: Fraction) -> Fraction:
        """A lane-change condition's right-hand side (``lanechange``: from ``Protocol.condition_rhs``) [m]."""
        from ..sim.lanechange import _rhs

        return _rhs(self.protocol, self.interp, p, cid, **args)

    def _draw_multilane(self, c: Chooser, p: Params, kind: str) -> Case:
        v_top = min(p.iv.v_max, p.hv.v_max)
        speeds = self.speeds(p)
        same = c.bias(("same", "free"), "speed pattern", ("free",)) == "same"
        v0 = c.number(Fraction(0), v_top, SPEED_DEN, "v", speeds)

        def speed(label: str) -> Fraction:
            return v0 if same else c.number(Fraction(0), v_top, SPEED_DEN, label, speeds)

        notes: list[str] = []
        request = [Fraction(0), Fraction(1), Fraction(10), Fraction(50)]
        vehicles: list[VehicleSpec] = []
        if kind == "ml-hv-light":
            # lane 1: [leader?] subject IV [follower?]; lane 0: the HV that turns its light on (-> lane 1)
            col1, k_s = self._subject_column(c, p, 1, speed, notes)
            subj = col1[k_s]
            v_h = speed("v_hv")
            yield_d = self.hypothesis_gap(p, "multi.iv.yield", "iv", subj.v, v_h, Fraction(0))
            off = c.number(Fraction(-20), Fraction(80), 100, "offset",
                           [Fraction(0), Fraction(1, 100), Fraction(1), yield_d / 2, yield_d, yield_d + 1])
            at = int(c.number(Fraction(0), Fraction(self.max_steps // 2), 1, "request_at", request))
            hv = VehicleSpec("hv", subj.x + off, v_h, 0, 1, at)
            behind = c.choice((None, "iv", "hv"), "hv follower class")
            col0 = [hv]
            if behind is not None:
                col0 = self._column(c, p, 0, ["hv", behind], [v_h, speed("v0[1]")], hv.x, "l0-", notes)
                col0[0] = hv
            vehicles = col1 + col0
            notes.append(f"HV at offset {off} m ahead of the IV in lane 1 (yield distance {yield_d} m), light on at "
                         f"slot {at}")
        elif kind == "ml-iv-change":
            # lane 0: [leader?] subject IV (-> lane 1) [follower?]; lane 1: vehicle A ahead, B behind A
            col0, k_s = self._subject_column(c, p, 0, speed, notes)
            subj = col0[k_s]
            cls1 = [c.choice(("iv", "hv"), "class A"), c.choice(("iv", "hv"), "class B")]
            vs1 = [speed("vA"), speed("vB")]
            d_i = self._lane_rhs(p, "iv.i", v=subj.v, vL=vs1[0])
            off = c.number(Fraction(-30), Fraction(120), 100, "offset", [d_i, d_i + Fraction(1, 1000), Fraction(0)])
            col1 = self._column(c, p, 1, cls1, vs1, subj.x + off, "l1-", notes)
            at = int(c.number(Fraction(0), Fraction(self.max_steps // 2), 1, "request_at", request))
            col0[k_s] = VehicleSpec("iv", subj.x, subj.v, 0, 1, at)
            vehicles = col0 + col1
            notes.append(f"IV requests lane 1 at slot {at}; A at offset {off} m (condition (i) boundary {d_i} m)")
        else:  # ml-fig5: three lanes of two; the front vehicles request 1 -> 0, 0 -> 1, -1 -> 0
            for lane, target in ((1, 0), (0, 1), (-1, 0)):
                cls = [c.choice(("iv", "hv"), f"class{lane}[{i}]") for i in range(2)]
                vs = [speed(f"v{lane}[{i}]") for i in range(2)]
                shift = Fraction(0) if lane == 0 else c.number(Fraction(-40), Fraction(40), 100, f"shift{lane}",
                                                              [Fraction(0), Fraction(17), Fraction(-17)])
                col = self._column(c, p, lane, cls, vs, Fraction(17) + shift, f"l{lane}-", notes)
                at = int(c.number(Fraction(0), Fraction(self.max_steps // 2), 1, f"request_at{lane}", request))
                col[0] = replace(col[0], target_lane=target, request_at=at)
                vehicles.extend(col)
        # shift so that every x >= 0 (cosmetic), then behaviours
        low = min(v.x for v in vehicles)
        vehicles = [replace(v, x=v.x - low) for v in vehicles]
        leader: dict[int, tuple[Segment, ...]] = {}
        for lane in sorted({v.lane for v in vehicles}, reverse=True):
            front = max((v for v in vehicles if v.lane == lane), key=lambda v: v.x)
            segs = self._leader(c, p, front.cls, front.v, p.vehicle(front.cls).a_min)
            if segs:
                leader[lane] = segs
        hv_actions: dict[int, tuple[Segment, ...]] = {}
        for i, v in enumerate(vehicles):
            if v.cls == "hv":
                segs = self._hv_behaviour(c, p, i)
                if segs:
                    hv_actions[i] = segs
        choice = c.choice(self.iv_choices, "iv_choice")
        steps = int(c.number(Fraction(50), Fraction(max(50, self.max_steps)), 1, "steps",
                             [Fraction(self.max_steps), Fraction(300), Fraction(150)]))
        sc = Scenario(f"hunt-{kind}", tuple(vehicles), steps, leader, hv_actions, choice)
        return Case(kind, p, sc, tuple(notes))

    def corner_cases(self) -> list[Case]:
        """``corners`` drawn into cases, the ones exercising the most rows of the protocol's rule table
        first (a stable sort: the order of ``corners`` among equals). Cached: the same list for every
        property."""
        hit = self._values.get("corner cases")
        if hit is None:
            cases = [self.draw(ScriptedChooser(sc)) for sc in self.corners()]
            hit = self._values["corner cases"] = sorted(cases, key=lambda c: -len(self.rows_used(c)))
        return hit  # type: ignore[no-any-return]

    def rows_used(self, case: Case) -> set[str]:
        """The rule-table rows the vehicles of a single-lane case follow with (empty for multi-lane)."""
        vs = case.scenario.vehicles
        if len({v.lane for v in vs}) > 1:
            return set()
        classes, platoons = [v.cls for v in vs], [v.platoon for v in vs]
        return {self.rule_key(classes, i, platoons) for i in range(1, len(vs))}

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
        return tuple(Segment(c.number(a_min, a_max, ACCEL_DEN, f"accel[{j}]", acc), self._slots(c, f"slots[{j}]"))
                     for j in range(n))

    def _slots(self, c: Chooser, label: str) -> int:
        """A number of slots in 1..max_steps (the hunter prefers SLOT_COUNTS)."""
        return int(c.number(Fraction(1), Fraction(self.max_steps), 1, label, [Fraction(k) for k in SLOT_COUNTS]))

    def _hv_behaviour(self, c: Chooser, p: Params, i: int) -> tuple[Segment, ...]:
        mode = c.bias(("nominal", "close-in", "free"), f"hv[{i}] behaviour", ("nominal", "free"))
        if mode == "nominal":
            return ()
        if mode == "close-in":
            return (Segment(p.hv.a_max, self.max_steps),)
        acc = self.accels(p, "hv")
        n = c.integer(1, 3, f"hv[{i}] segments")
        return tuple(Segment(c.number(p.hv.a_min, p.hv.a_max, ACCEL_DEN, f"hv[{i}] accel[{j}]", acc),
                             self._slots(c, f"hv[{i}] slots[{j}]")) for j in range(n))


def scenarios(space: ScenarioSpace) -> Any:
    """A Hypothesis strategy of ``Case`` over *space* (composite over the same choices)."""
    from hypothesis import strategies as st

    @st.composite
    def _cases(draw: Any) -> Case:
        return space.draw(_DrawChooser(draw))

    return _cases()


class _DrawAdapter:
    """``st.composite``'s draw in the shape of ``st.data()`` (``draw(strategy, label=...)``)."""

    def __init__(self, draw: Any) -> None:
        self._draw = draw

    def draw(self, strategy: Any, label: str | None = None) -> Any:
        return self._draw(strategy)


class _DrawChooser(HypothesisChooser):
    def __init__(self, draw: Any) -> None:
        super().__init__(_DrawAdapter(draw))

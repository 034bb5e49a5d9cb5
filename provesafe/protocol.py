"""The protocol as data: distances, the rule table, the leader prediction, the lane-change conditions.

A ``Protocol`` is what every engine consumes. It never holds code that re-types a formula: the
engines ask it for sympy expressions (``distance``, ``rule_distance``, ``leader_prediction``,
``condition_rhs``) under an ``Interpretation`` and turn them into their own forms.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import sympy as sp

from .distances import Distance
from .errors import UnknownName, did_you_mean
from .interpretations import AMBIGUITIES, Interpretation
from .vocabulary import SYM

K = sp.Symbol("k", integer=True, nonnegative=True)
"""The horizon index k of MPC (5) (slot t+kh), in prediction expressions."""

CLASSES = ("iv", "hv")


@dataclass(frozen=True)
class Rule:
    """One row of the rule table: which distance a vehicle keeps and with which braking.

    distance: a distance name (``D0``, ``D1``, ``ds``); a: ``a_i`` or ``a_h``, the deceleration put
    in the distance's ``a`` slot and the braking the vehicle plans with; source: the paper's passage.
    """

    distance: str
    a: str
    source: str


@dataclass(frozen=True)
class Prediction:
    """How MPC (5) predicts the leader over the horizon (slot k = 0..N-1).

    speed: the leader speed v^Lead_{t+kh} the distance is evaluated with; advance: the speed with
    which x^Lead advances over slot k, x^Lead_{t+(k+1)h} = x^Lead_{t+kh} + advance h. Both are
    expressions in ``vL`` (the known v^Lead_{t-h}), ``a``, ``h`` and ``k``. ``None`` means the
    interpretation ``lead.index`` decides; clip ``None`` means ``lead.clip`` decides.
    """

    speed: sp.Expr | None = None
    advance: sp.Expr | None = None
    clip: bool | None = None
    accel: str | None = None  # 'rule' | 'hardest'; None: lead.accel decides
    source: str = "MPC (5)"


@dataclass(frozen=True)
class Condition:
    """A lane-change condition: ``gap >= distance(args) + extra`` (or ``>`` when strict).

    gap names which separation is meant (e.g. ``ahead_j``: x(c^j) - x(c^i)); args map the distance's
    slots to expressions (``vF`` is the speed of the vehicle behind, ``vL`` of the one ahead).
    """

    id: str
    who: str
    gap: str
    distance: str
    args: Mapping[str, sp.Expr]
    extra: sp.Expr
    strict: bool
    source: str


@dataclass(frozen=True)
class Protocol:
    """A complete protocol: the paper's (``lmk``) or a variant of it."""

    id: str
    title: str
    description: str
    distances: Mapping[str, Distance]
    rules: Mapping[str, Rule]
    prediction: Prediction
    conditions: Mapping[str, Condition]
    extends: str | None = None
    light_gate: tuple[str, ...] = ()
    """Conditions (ids of ``conditions`` with ``who == "hv"``) an HV must meet before its turn light may go on
    (Fig. 3, free -> wait). The paper gates free -> wait by nothing (``()``); a variant may require, e.g., the HV
    rule's (ii) so that the IV behind in the target lane, which reads an on light as processing and yields
    (following protocol (ii)), is never put into C^Yield with an unsatisfiable yield row."""
    yield_to: str = "all"
    """When C^Yield(t) is non-empty, which leader the yield row (``multi.iv.yield``) applies to (following protocol
    (ii)). ``all`` (the paper): the IV keeps the yield row to the nearest of its leaders in its lane and C^Yield,
    whichever that is, so a vehicle of C^Yield beyond its own leader switches its row to that leader to d_s.
    ``nearest``: only when the nearest is itself in C^Yield; otherwise the IV keeps its ordinary row to its own
    leader, which stands between it and every vehicle of C^Yield."""
    yield_gap: bool = False
    """Whether an IV yields to a vehicle of C^Yield only while its gap to it is at least the yield row's distance
    (``multi.iv.yield`` at the two vehicles' speeds; ``[gates] iv_yield_gap``). The paper (``False``): to every
    vehicle of C^Yield, at any gap. With the gate a vehicle of C^Yield below the yield row is not yielded to (the IV
    keeps its rows to the others); the HV rule's (ii) and condition (iii) are the same inequality at the start of
    a lane change, so a vehicle cannot start merging in front of an IV that does not yield to it."""
    iv_hv_behind: str | None = None
    """The multi-lane following protocol for an IV followed by an HV (``[multilane] iv_hv_behind``): ``d1`` -- it
    keeps D1_s and brakes with a^h_min, as Theorem 2 (ii) asks in a single lane; ``literal`` -- its row depends on
    its leader only; None (the paper, which does not say): the reading ``multi.iv-hv-behind`` decides."""
    hv_target_set: str = "lane"
    """Which vehicles the HV multi-lane rule counts as in the target lane when it picks c^j1 (nearest ahead) and c^i
    (nearest behind) (``[multilane] hv_target_set``): ``lane`` (the paper) -- beta_t(c) = alpha_t(c^h), vehicles
    whose current lane is the target lane; ``lane-or-merging`` -- also a vehicle that is changing into that lane
    (state wait or processing at t-h with alpha_t(c) = alpha_t(c^h)), as C^Yield counts vehicles changing into an
    IV's lane. ``claims.lane_change.hv_target_member`` is the one place that decides it."""
    origin: str | None = field(default=None, compare=False)

    # -- distances -----------------------------------------------------------------------------
    def distance(self, name: str, interp: Interpretation | None = None, *, initial: bool = False) -> Distance:
        """The distance *name* under *interp* (``d0.sign`` and ``ds.dmin`` applied).

        initial: the distance as an initial condition / invariant (Theorems 1-2's hypothesis, the HV rule) rather
        than in MPC (5)'s constraints; only the reading ``d0.initial=floored`` (the minimal repair of Theorem 1)
        tells the two uses apart: there the initial condition is max(D0_s, d_min - a h^2/2), the MPC as printed."""
        interp = interp or Interpretation()
        if name not in self.distances:
            raise UnknownName(f"{name!r} is not a distance of protocol {self.id}", field="distance", value=name,
                              hint=did_you_mean(name, list(self.distances)))
        d = self.distances[name]
        expr = d.expr
        if name == "D0":
            sign = interp.get("d0.sign")
            if sign == "clip0":
                expr = sp.Max(0, expr)
            elif sign == "floor":
                expr = sp.Max(expr, SYM["d_min"] - SYM["a"] * SYM["h"] ** 2 / 2)
            if initial and sign != "floor" and interp.get("d0.initial") == "floored":
                expr = sp.Max(expr, SYM["d_min"] - SYM["a"] * SYM["h"] ** 2 / 2)
        if name == "ds" and interp.get("ds.dmin") == "with-dmin":
            expr = expr + SYM["d_min"]
        return replace(d, expr=expr)

    def call(self, name: str, interp: Interpretation | None = None, /, **args: sp.Expr) -> sp.Expr:
        """The distance *name* under *interp* with its slots filled by *args*."""
        return self.distance(name, interp).call(**args)

    # -- rule table ----------------------------------------------------------------------------
    def rule(self, key: str) -> Rule:
        """The rule-table row *key* (e.g. ``single.iv.follower-hv``)."""
        if key not in self.rules:
            raise UnknownName(f"{key!r} is not a rule of protocol {self.id}", field="rules", value=key,
                              hint=did_you_mean(key, list(self.rules)))
        return self.rules[key]

    def rule_key(self, scope: str, own: str, leader: str | None, follower: str | None,
                 interp: Interpretation | None = None, *, yielding: bool = False,
                 platoon_with_hv_behind: bool = False) -> str:
        """Which row of the rule table applies to a vehicle.

        scope: ``single`` (Section II) or ``multi`` (Section III.A); own / leader / follower: ``iv``,
        ``hv`` or None (no such vehicle); yielding: C^Yield(t) is not empty (multi-lane (ii));
        platoon_with_hv_behind: the vehicle is a non-tail member of a platoon followed by an HV.
        """
        interp = interp or Interpretation()
        if own == "hv":
            return "single.hv" if scope == "single" else "multi.hv"
        if scope == "single":
            if follower == "hv":
                return "single.iv.follower-hv"
            if platoon_with_hv_behind and interp.get("platoon.hv-behind") == "all-a_h":
                return "single.platoon.hv-behind"
            return "single.iv.follower-iv"
        if follower == "hv" and (self.iv_hv_behind or interp.get("multi.iv-hv-behind")) == "d1":
            return "single.iv.follower-hv"
        if yielding:
            return "multi.iv.yield"
        return "multi.iv.leader-hv" if leader == "hv" else "multi.iv.leader-iv"

    def rule_distance(self, key: str, interp: Interpretation | None = None, *, v: sp.Expr | None = None,
                      vL: sp.Expr | None = None, initial: bool = False) -> sp.Expr:
        """The distance [m] the rule *key* asks for, with ``a`` set to the rule's braking symbol.

        v, vL: own and leader speed (default: the symbols ``v``, ``vL``). The multi-lane HV row
        follows ``multi.hv-distance``. initial: as an initial condition rather than in MPC (5) (``distance``).
        """
        interp = interp or Interpretation()
        rule = self.rule(key)
        name = rule.distance
        if key == "multi.hv" and interp.get("multi.hv-distance") == "ds" and "ds" in self.distances:
            name = "ds"
        d = self.distance(name, interp, initial=initial)
        args: dict[str, sp.Expr] = {}
        for slot in d.args:
            if slot == "v":
                args["v"] = SYM["v"] if v is None else v
            elif slot == "vL":
                args["vL"] = SYM["vL"] if vL is None else vL
            elif slot == "a":
                args["a"] = SYM[rule.a]
            else:
                args[slot] = SYM[slot]
        return d.call(**args)

    # -- leader prediction ---------------------------------------------------------------------
    def prediction_accel(self, rule_a: str, interp: Interpretation | None = None) -> str:
        """The deceleration symbol name the leader is predicted with (``a_i`` or ``a_h``)."""
        interp = interp or Interpretation()
        mode = self.prediction.accel or interp.get("lead.accel")
        return "a_i" if mode == "hardest" else rule_a

    def leader_prediction(self, interp: Interpretation | None = None) -> tuple[sp.Expr, sp.Expr]:
        """(speed_k, advance_k): the predicted leader speed in the distance and the speed the leader
        position advances with over slot k, as expressions in vL, a, h and k (MPC (5))."""
        interp = interp or Interpretation()
        vL, a, h = SYM["vL"], SYM["a"], SYM["h"]
        if self.prediction.speed is not None and self.prediction.advance is not None:
            speed, advance = self.prediction.speed, self.prediction.advance
        else:
            index = interp.get("lead.index")
            speed = vL + (K + 1) * a * h
            if index == "recursive":
                advance = speed
            elif index == "hold":
                speed = advance = vL + a * h
            else:  # shifted
                advance = vL + (K + 2) * a * h
        clip = self.prediction.clip if self.prediction.clip is not None else interp.get("lead.clip") == "clip"
        if clip:
            speed, advance = sp.Max(0, speed), sp.Max(0, advance)
        return speed, advance

    def prediction_dependencies(self) -> tuple[str, ...]:
        """The ambiguities the leader prediction of this protocol depends on."""
        deps = []
        if self.prediction.speed is None:
            deps.append("lead.index")
        if self.prediction.clip is None:
            deps.append("lead.clip")
        if self.prediction.accel is None:
            deps.append("lead.accel")
        return tuple(deps)

    # -- lane change ---------------------------------------------------------------------------
    def condition(self, cid: str) -> Condition:
        if cid not in self.conditions:
            raise UnknownName(f"{cid!r} is not a lane-change condition of protocol {self.id}", field="conditions",
                              value=cid, hint=did_you_mean(cid, list(self.conditions)))
        return self.conditions[cid]

    def condition_rhs(self, cid: str, interp: Interpretation | None = None) -> sp.Expr:
        """The right-hand side [m] of condition *cid*; ``a`` is the lane-change a_min (``lane.a``)."""
        interp = interp or Interpretation()
        c = self.condition(cid)
        d = self.distance(c.distance, interp)
        a_lane = SYM["a_i"] if interp.get("lane.a") == "iv" else SYM["a_h"]
        args = {slot: c.args.get(slot, SYM[slot]).xreplace({SYM["a"]: a_lane}) for slot in d.args}
        return d.call(**args) + c.extra.xreplace({SYM["a"]: a_lane})

    # -- identity ------------------------------------------------------------------------------
    def canonical(self) -> dict[str, object]:
        """A canonical, JSON-ready description of the whole definition (for hashing and reports)."""
        return {
            "id": self.id,
            "distances": {n: {"args": list(d.args), "expr": sp.srepr(d.expr)}
                          for n, d in sorted(self.distances.items())},
            "rules": {k: [r.distance, r.a] for k, r in sorted(self.rules.items())},
            "prediction": [None if self.prediction.speed is None else sp.srepr(self.prediction.speed),
                           None if self.prediction.advance is None else sp.srepr(self.prediction.advance),
                           self.prediction.clip, self.prediction.accel],
            "conditions": {k: [c.who, c.gap, c.distance, {s: sp.srepr(e) for s, e in sorted(c.args.items())},
                               sp.srepr(c.extra), c.strict] for k, c in sorted(self.conditions.items())},
            # only when set, so the protocols without a gate (the paper's, earlier variants) keep their hashes
            **({"light_gate": list(self.light_gate)} if self.light_gate else {}),
            **({"yield_to": self.yield_to} if self.yield_to != "all" else {}),
            **({"yield_gap": True} if self.yield_gap else {}),
            **({"iv_hv_behind": self.iv_hv_behind} if self.iv_hv_behind else {}),
            **({"hv_target_set": self.hv_target_set} if self.hv_target_set != "lane" else {}),
        }

    def hash(self) -> str:
        """A short stable hash of the definition (sha256 of the canonical form).

        Computed once per protocol object and kept on it (a protocol is immutable: its tables are never edited
        after construction, and ``dataclasses.replace`` makes a new object); the canonical form prints every
        expression, which costs milliseconds, and ``Setting.of`` asks for the hash at every lookup."""
        cached = self.__dict__.get("_hash")
        if cached is None:
            text = json.dumps(self.canonical(), sort_keys=True)
            cached = hashlib.sha256(text.encode()).hexdigest()[:16]
            object.__setattr__(self, "_hash", cached)
        return str(cached)

    def summary(self) -> dict[str, object]:
        """Readable description (expressions as text), for `provesafe list` and reports."""
        return {
            "id": self.id, "title": self.title, "extends": self.extends, "hash": self.hash(),
            "distances": {n: {"args": list(d.args), "expr": str(d.expr), "source": d.source}
                          for n, d in self.distances.items()},
            "rules": {k: {"distance": r.distance, "a": r.a, "source": r.source} for k, r in self.rules.items()},
            "prediction": {"speed": str(self.prediction.speed) if self.prediction.speed is not None else
                           "by interpretation lead.index",
                           "clip": self.prediction.clip if self.prediction.clip is not None else
                           "by interpretation lead.clip"},
            "conditions": {k: {"who": c.who, "gap": c.gap, "rhs": str(self.condition_rhs(k)),
                               "strict": c.strict, "source": c.source} for k, c in self.conditions.items()},
            **({"light_gate": list(self.light_gate)} if self.light_gate else {}),
            **({"yield_to": self.yield_to} if self.yield_to != "all" else {}),
            **({"yield_gap": True} if self.yield_gap else {}),
            **({"iv_hv_behind": self.iv_hv_behind} if self.iv_hv_behind else {}),
            **({"hv_target_set": self.hv_target_set} if self.hv_target_set != "lane" else {}),
        }


def ambiguity_ids() -> list[str]:
    return list(AMBIGUITIES)

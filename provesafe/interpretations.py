"""The ambiguous passages of the paper, each with its named readings.

An ``Ambiguity`` is one passage that admits more than one reasonable reading; each reading is an
option with a short name. An ``Interpretation`` picks one option per ambiguity (the default
where nothing is said). Engines report their verdicts per interpretation, and never pick the
reading that makes a verdict come out a particular way: each reading is reported on.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from .errors import UnknownName, did_you_mean


@dataclass(frozen=True)
class Ambiguity:
    """One passage of the paper with its readings (``options``: name -> meaning)."""

    id: str
    passage: str
    question: str
    options: Mapping[str, str]
    default: str
    affects: tuple[str, ...] = ()
    out_of_model: tuple[str, ...] = ()
    """Options that describe behaviour outside the paper's model (reported, never counted as a refutation of
    the paper without their name)."""


AMBIGUITIES: dict[str, Ambiguity] = {a.id: a for a in (
    Ambiguity(
        "lead.index", "MPC (5): x^Lead_{t+(k+1)h} = x^Lead_{t+kh} + (v^Lead_{t+(k-1)h} + a_min h) h",
        "Which leader speed does the prediction advance with? For k >= 1 the speed v^Lead_{t+(k-1)h} lies in "
        "the future and is not defined by the paper.",
        {"recursive": "v^Lead_{t+(k-1)h} is the predicted speed of the previous slot (v^Lead_{t-h} known): the "
                      "leader brakes every slot, speed over slot k = vL + (k+1) a h",
         "hold": "only v^Lead_{t-h} is known: the leader brakes for one slot and then holds its speed, "
                 "speed over slot k = vL + a h",
         "shifted": "the index is a typo for v^Lead_{t+kh}: the position advances with vL + (k+2) a h while the "
                    "distance uses vL + (k+1) a h"},
        "recursive", ("prove", "certify", "simulate")),
    Ambiguity(
        "lead.clip", "MPC (5) leader prediction; eq. (3) v >= 0",
        "Is the predicted leader speed clipped at 0 (vehicles do not reverse)?",
        {"clip": "predicted speed max(0, ...)", "none": "unclipped: the predicted leader may reverse"},
        "clip", ("prove", "certify", "simulate")),
    Ambiguity(
        "lead.accel", "MPC (5): the a_min of the leader prediction",
        "Which deceleration predicts the leader: the a_min of the MPC (the rule table's braking), or the most "
        "rapid deceleration any leader can have (a^i_min)?",
        {"rule": "the a_min the MPC uses (literal)", "hardest": "a^i_min, the hardest braking of any vehicle"},
        "rule", ("prove", "certify", "simulate")),
    Ambiguity(
        "d0.sign", "eq. (6) and the remark after it ('can be as small as d_min - a_min h^2/2')",
        "May D0_s be negative (when the leader is much faster), or is it bounded below?",
        {"raw": "as written; negative when vL >> v",
         "clip0": "max(0, D0_s)",
         "floor": "max(D0_s, d_min - a h^2/2), the remark read as a floor"},
        "raw", ("prove", "certify", "simulate")),
    Ambiguity(
        "d0.initial",
        "Theorems 1-2's initial condition; the remark after eq. (6) ('can be as small as d_min - a h^2/2')",
        "Does the remark's floor belong to the initial condition only (MPC (5)'s constraints as printed)?",
        {"as-mpc": "the initial condition is the rule distance exactly as MPC (5) uses it",
         "floored": "the minimal repair of Theorem 1: MPC (5)'s constraints keep D0_s as printed (per d0.sign); the "
                    "initial condition, the induction invariant and the HV rule are gap >= max(D0_s, d_min - a h^2/2)"},
        "as-mpc", ("prove",)),
    Ambiguity(
        "ds.dmin", "Section II.A quotation of d_s from ref. [3]",
        "Does d_s include the minimal gap d_min?",
        {"quoted": "v^2/(-2a) + v h - a h^2/2, as quoted", "with-dmin": "the quotation plus d_min"},
        "quoted", ("prove", "certify", "simulate")),
    Ambiguity(
        "safe", "Theorems 1-4: 'the system is safe'",
        "What does 'safe' mean?",
        {"positive-gap": "gap > 0 (point vehicles)", "min-gap": "gap >= d_min",
         "length": "gap > vehicle_length (vehicles of a given length)"},
        "positive-gap", ("prove", "simulate", "hunt")),
    Ambiguity(
        "infeasible", "MPC (5), Theorems 1-2: nothing is said for an infeasible MPC",
        "What does an IV do when its MPC has no feasible solution?",
        {"brake": "brake with its class's most rapid deceleration a^i_min",
         "rule-brake": "brake with the rule table's deceleration",
         "hold": "keep its previous speed"},
        "brake", ("prove", "simulate", "hunt")),
    Ambiguity(
        "lane.a", "Section III.B: 'assume all vehicles have the same parameter a_min'",
        "Which a_min do the lane-change protocol (i)-(iv), MPC (15) and Lemma 2 use?",
        {"iv": "a^i_min", "hv": "a^h_min"},
        "iv", ("prove", "simulate")),
    Ambiguity(
        "platoon.hv-behind", "Section II: 'if the platoon is followed by an HV, then all agents within the "
        "platoon can only decelerate with a^h_min'",
        "Which distance do the members of a platoon followed by an HV keep?",
        {"tail-only": "only the tail IV switches to D1_s (Theorem 2 (ii)); members keep D0_s(.,.,a^i_min)",
         "all-a_h": "every member keeps D0_s(., ., a^h_min) and brakes with a^h_min; the tail keeps D1_s"},
        "tail-only", ("prove", "simulate")),
    Ambiguity(
        "multi.hv-distance", "Rule for HVs in multi-lane traffic; proof of Theorem 3",
        "Which distance does an HV in state free or wait keep to its leader c^j2?",
        {"d0": "D0_s(v, vL, a^h_min), the single-lane rule", "ds": "d_s(v, a^h_min), as the proof of Theorem 3 says"},
        "d0", ("prove", "simulate")),
    Ambiguity(
        "multi.iv-hv-behind", "Protocol for IVs in state free or wait when following other vehicles",
        "The multi-lane following protocol does not mention an HV behind the IV. Does Theorem 2 (ii) (D1_s) "
        "still apply?",
        {"literal": "no: the distance depends on the leader only", "d1": "yes: an IV followed by an HV keeps D1_s"},
        "literal", ("simulate",)),
    Ambiguity(
        "cstar", "MPC (15): C*_{I2}(t) = C+_{I2} U (C+_{I2}(t) n {processing})",
        "The formula equals C+_{I2}; the text says it should contain vehicles that start processing later.",
        {"literal": "C*_{I2} = C+_{I2}", "intended": "C+_{I2} plus vehicles ahead that enter processing later"},
        "literal", ("simulate",)),
    Ambiguity(
        "lemma2.cos", "Lemma 2, eq. (16): d_s^2 [1 - cos(d_s / h)] > 3 W_l^2",
        "d_s / h is a speed (m/s), not an angle. What is the argument of cos?",
        {"literal": "d_s / h as printed (dimensionally inconsistent)",
         "arc": "d_s / rho with rho = d_s^2 / (3 W_l): the angle of an arc of length d_s"},
        "literal", ("prove",)),
    Ambiguity(
        "lemma2.sign", "Lemma 2: 'bound T_min from above by v_{t-h}/a_min'",
        "v/a_min is negative (a_min < 0). Which time is meant?",
        {"literal": "v/a_min as printed", "magnitude": "-v/a_min, the time to stop"},
        "literal", ("prove",)),
    Ambiguity(
        "model.leader", "Theorem 2 (ii) ('c^i can brake with a^h_min'); Section II ('HVs ... can brake less "
        "strongly than intelligent vehicles'); the following protocol of Section III.A",
        "How hard may a vehicle's leader brake? The paper's model bounds each vehicle by its class and row: an HV "
        "by a^h_min, an IV by its rule row's a (a^h_min when followed by an HV under Theorem 2 (ii)).",
        {"model": "as the paper's model allows: an HV's leader is an HV (a^h_min) or an IV followed by it, braking "
                  "with its row's a (single lane: a^h_min; multi-lane: per multi.iv-hv-behind); an HV leads with "
                  "at most a^h_min",
         "hardest": "outside the paper's model: any leader may brake with a^i_min (an IV that ignores Theorem 2 "
                    "(ii), an HV braking like an IV)"},
        "model", ("prove", "certify"), out_of_model=("hardest",)),
    Ambiguity(
        "model.hv-mpc", "Rule for HVs in single lane traffic: 'HVs follow their lead vehicles with separation "
        "distance larger than D0_s(.,.,a^h_min)'; MPC (5) governs IVs",
        "Do MPC (5)'s claims (braking feasibility, recursive feasibility, the leader prediction) apply to an HV?",
        {"rule": "no: HVs drive by the HV rule (the hv.rule-* claims); MPC (5) claims of HV rows are out of scope",
         "mpc": "outside the paper's model: an HV plans with MPC (5) like an IV, with its rule row"},
        "rule", ("certify",), out_of_model=("mpc",)),
)}


@dataclass(frozen=True)
class Interpretation:
    """A choice of one option per ambiguity; missing ambiguities take their default."""

    choices: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for key, value in self.choices.items():
            if key not in AMBIGUITIES:
                raise UnknownName(f"{key!r} is not a known ambiguity", field="interpretation", value=key,
                                  hint=did_you_mean(key, list(AMBIGUITIES)))
            opts = AMBIGUITIES[key].options
            if value not in opts:
                raise UnknownName(f"{value!r} is not a reading of {key}", field=f"interpretation.{key}",
                                  value=value, hint=did_you_mean(value, list(opts)))

    def get(self, ambiguity: str) -> str:
        """The option chosen for *ambiguity* (its default when not chosen)."""
        if ambiguity not in AMBIGUITIES:
            raise KeyError(ambiguity)
        return self.choices.get(ambiguity, AMBIGUITIES[ambiguity].default)

    def restricted(self, ambiguities: Iterable[str]) -> Interpretation:
        """Only the choices for *ambiguities* (the ones a result depends on), defaults included."""
        return Interpretation({a: self.get(a) for a in sorted(ambiguities)})

    @property
    def name(self) -> str:
        """A stable name: ``default`` or ``a=x,b=y`` for the non-default choices."""
        items = [f"{k}={v}" for k, v in sorted(self.choices.items()) if v != AMBIGUITIES[k].default]
        return ",".join(items) if items else "default"

    def label(self) -> str:
        """All choices, defaults included, as ``a=x,b=y``."""
        return ",".join(f"{k}={v}" for k, v in sorted(self.choices.items())) or "default"

    def to_dict(self) -> dict[str, str]:
        return dict(sorted(self.choices.items()))

    def out_of_model(self) -> list[str]:
        """The chosen readings that describe behaviour outside the paper's model (``AMBIGUITY=READING``)."""
        return [f"{k}={v}" for k, v in sorted(self.choices.items()) if v in AMBIGUITIES[k].out_of_model]

    @classmethod
    def parse(cls, text: str) -> Interpretation:
        """Parse ``default`` or ``lead.clip=none,d0.sign=floor`` (no evaluation of the text)."""
        text = text.strip()
        if text in ("", "default", "paper"):
            return cls({})
        choices: dict[str, str] = {}
        for part in text.split(","):
            if "=" not in part:
                raise UnknownName("must be 'default' or a list of AMBIGUITY=READING separated by commas",
                                  field="--interpretation", value=text,
                                  hint="e.g. --interpretation lead.clip=none,d0.sign=floor; see provesafe list.")
            key, value = (s.strip() for s in part.split("=", 1))
            if key in choices:
                raise UnknownName(f"names the ambiguity {key!r} twice ({key}={choices[key]} and {key}={value}); "
                                  "one reading per ambiguity", field="--interpretation", value=text,
                                  hint="Give each ambiguity once; to compare readings, run once per reading "
                                       "(or leave --interpretation out: every reading is reported).")
            choices[key] = value
        return cls(choices)


def readings(ambiguities: Iterable[str], base: Interpretation | None = None) -> list[Interpretation]:
    """Every combination of the options of *ambiguities* (others as in *base*), default first.

    Where *base* fixes an ambiguity explicitly, only that reading is taken.
    """
    base = base or Interpretation()
    ids = sorted(set(ambiguities))
    axes = []
    for a in ids:
        if a in base.choices:
            axes.append([base.choices[a]])
        else:
            amb = AMBIGUITIES[a]
            axes.append([amb.default] + [o for o in amb.options if o != amb.default])
    out = []
    for combo in itertools.product(*axes):
        choices = dict(zip(ids, combo, strict=True))
        if not any(all(choices.get(k) == v for k, v in rule.items()) and not all(base.choices.get(k) == v
                                                                                   for k, v in rule.items())
                   for rule in SAME_AS_ANOTHER):
            out.append(Interpretation(choices))
    return out


SAME_AS_ANOTHER: tuple[dict[str, str], ...] = (
    # d0.initial=floored floors the initial condition; d0.sign=floor has already floored D0_s everywhere, so
    # with it the reading is d0.initial=as-mpc's, and no engine decides it twice
    {"d0.initial": "floored", "d0.sign": "floor"},
)
"""Combinations of options that make the same claims as another reading: ``readings`` leaves them out (unless
the caller's *base* chose them explicitly), so that every engine decides the same set of readings."""

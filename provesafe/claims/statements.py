"""Margins for statements of the paper that the Theorem claims do not cover (decided in ``prove/statements.py``).

Each function asks the protocol for its distances (``Protocol.call``) and composes them with the
paper's comparison of that passage; none re-types a distance:

* ``equal_speed_identity``: the remark after eq. (6), D0_s(v, v, a_min) = d_min - a_min h^2/2;
* ``platoon_floor``: Section II.C's platoon bound d >= a_min h^2/2 + d_min, at any two speeds;
* ``ds_over_stopping``: Section II.A's remark d_s(v, a_min) > v^2/(-2 a_min) (ref. [3]);
* ``length_threshold``: the gap at which vehicles of the params' length touch (reading ``safe=length``);
* ``lemma2_rho_gap``: Lemma 2's turning radius rho = d_s^2/(3 W_l) against 3 W_l/2, and its square form.
"""

from __future__ import annotations

from fractions import Fraction

import sympy as sp

from ..interpretations import Interpretation
from ..params import Params
from ..protocol import Protocol
from ..vocabulary import SYM
from . import safety
from .lane_change import lemma2
from .single_lane import Bound, Claim, speed_box

v, vL, gap, h, d_min, v_max, W = (SYM[n] for n in ("v", "vL", "gap", "h", "d_min", "v_max", "W"))
a_i = SYM["a_i"]


def _d0(protocol: Protocol, interp: Interpretation, speed: sp.Expr, lead: sp.Expr) -> sp.Expr:
    return protocol.call("D0", interp, v=speed, vL=lead, a=a_i)


def equal_speed_identity(protocol: Protocol, interp: Interpretation) -> Claim:
    """D0_s(v, v, a^i_min) - (d_min - a^i_min h^2/2) >= 0 and its negative >= 0 for v in [0, v_max]: the
    remark after eq. (6) ("can be as small as d_min - a_min h^2/2, independent of velocity") as an identity [m]."""
    e = _d0(protocol, interp, v, v) - (d_min - a_i * h ** 2 / 2)
    return Claim("d0-equal-speeds", "D0_s(v, v, a_i) = d_min - a_i h^2/2", (v,),
                 (Bound(v, "v >= 0"), Bound(v_max - v, "v <= v_max")),
                 {"D0_s(v, v) - (d_min - a h^2/2)": e, "(d_min - a h^2/2) - D0_s(v, v)": -e},
                 source="remark after eq. (6)")


def platoon_floor(protocol: Protocol, interp: Interpretation) -> Claim:
    """D0_s(v, vL, a^i_min) - (a^i_min h^2/2 + d_min) >= 0 for all v, vL in [0, v_max]: the platoon spacing
    bound printed after Table I, at unequal speeds (members move at "almost the same velocity") [m]."""
    return Claim("platoon-floor", "D0_s(v, vL, a_i) >= a_i h^2/2 + d_min", (v, vL), tuple(speed_box()),
                 {"D0_s(v, vL) - (a h^2/2 + d_min)": _d0(protocol, interp, v, vL) - (a_i * h ** 2 / 2 + d_min)},
                 source="Section II.C, after Table I")


def ds_over_stopping(protocol: Protocol, interp: Interpretation) -> Claim:
    """d_s(v, a^i_min) - v^2/(-2 a^i_min) > 0 for v in [0, v_max]: Section II.A's remark that ref. [3]'s
    distance exceeds the stopping distance v^2/(-2 a_min) (the paper's own comparison term) [m]."""
    e = protocol.call("ds", interp, v=v, a=a_i) - v ** 2 / (-2 * a_i)
    return Claim("ds-over-stopping", "d_s(v, a_i) > v^2/(-2 a_i)", (v,),
                 (Bound(v, "v >= 0"), Bound(v_max - v, "v <= v_max")), {"d_s(v) - v^2/(-2a)": e},
                 source="Section II.A, remark after eq. (6)")


def length_threshold(params: Params) -> Fraction:
    """The gap [m] at or below which two vehicles of the params' length touch (``safe=length``, ``safety``)."""
    return safety.collision(Interpretation({"safe": "length"}), params).threshold


def length_base(protocol: Protocol, rule_key: str, interp: Interpretation, length: sp.Expr,
                hypothesis: sp.Expr) -> Claim:
    """Theorem 1's hypothesis (gap >= the rule distance, gap > 0) against the length threshold: gap - L > 0."""
    return Claim("length-base", "the initial condition implies gap > L", (v, vL, gap),
                 (*speed_box(), Bound(gap - hypothesis, "initial condition"), Bound(gap, "gap > 0", True)),
                 {"t": gap - length}, source="Theorem 1; reading safe=length")


def lemma2_rho_gap(protocol: Protocol, interp: Interpretation) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
    """(rho - 3 W_l/2, d_s^2 - 9 W_l^2/2, d_s): Lemma 2's turning-radius hypothesis, the square form of its
    first hypothesis d_s > 3 W_l/sqrt 2, and d_s(v, a_min) itself [m, m^2, m]."""
    lem = lemma2(protocol, interp)
    return lem.rho - 3 * W / 2, lem.ds ** 2 - 9 * W ** 2 / 2, lem.ds

"""The paper's protocol (Liu, Ma, Kumar), id ``lmk``, as data."""

from __future__ import annotations

import functools

import sympy as sp

from ..distances import paper_distances
from ..protocol import Condition, Prediction, Protocol, Rule
from ..vocabulary import SYM

v, vL, vF, a, a_h, v_max, T = (SYM[n] for n in ("v", "vL", "vF", "a", "a_h", "v_max", "T"))

RULES = {
    "single.iv.follower-iv": Rule(
        "D0", "a_i", "Theorem 2 (i): IV followed by an IV (or by nobody) keeps D0_s(v, vL, a^i_min)"
    ),
    "single.iv.follower-hv": Rule(
        "D1", "a_h", "Theorem 2 (ii): IV followed by an HV keeps D1_s and brakes with a^h_min"
    ),
    "single.platoon.hv-behind": Rule(
        "D0", "a_h", "Section II: members of a platoon followed by an HV decelerate with a^h_min"
    ),
    "single.hv": Rule("D0", "a_h", "Rule for HVs in single lane traffic: D0_s(v, vL, a^h_min)"),
    "multi.iv.leader-iv": Rule("D0", "a_i", "Following protocol (i): IV leader, D0_s(v, vL, a^i_min)"),
    "multi.iv.leader-hv": Rule("ds", "a_h", "Following protocol (i): HV leader, d_s(v, a^h_min)"),
    "multi.iv.yield": Rule("ds", "a_h", "Following protocol (ii): C^Yield non-empty, d_s(v, a^h_min)"),
    "multi.hv": Rule("D0", "a_h", "Rule for HVs in multi-lane traffic, state free/wait (distance: multi.hv-distance)"),
    "multi.hv.processing": Rule("ds", "a_h", "Rule for HVs in multi-lane traffic, state processing: d_s(v, a^h_min)"),
}


def _conditions() -> dict[str, Condition]:
    zero = sp.Integer(0)
    return {
        "iv.i": Condition(
            "iv.i",
            "iv",
            "ahead_j",
            "D0",
            {"v": v, "vL": vL, "a": a},
            zero,
            False,
            "Lane change protocol (i): x(c^j) - x(c^i) >= D0_s(v(c^i), v(c^j), a_min)",
        ),
        "iv.ii": Condition(
            "iv.ii",
            "iv",
            "ahead_l",
            "ds",
            {"v": v, "a": a},
            zero,
            False,
            "Lane change protocol (ii): x(c^l) - x(c^i) >= d_s(v(c^i), a_min)",
        ),
        "iv.iii": Condition(
            "iv.iii",
            "iv",
            "behind_iv",
            "ds",
            {"v": vF, "a": a},
            zero,
            False,
            "Lane change protocol (iii): x(c^i) - x(c^k) >= d_s(v(c^k), a_min), c^k in C-_I",
        ),
        "iv.iv": Condition(
            "iv.iv",
            "iv",
            "behind_hv",
            "ds",
            {"v": v_max, "a": a},
            v_max * T,
            False,
            "Lane change protocol (iv): x(c^i) - x(c^k) >= v_max T + d_s(v_max, a_min), c^k in C-_H",
        ),
        "hv.i": Condition(
            "hv.i",
            "hv",
            "target_ahead",
            "ds",
            {"v": v, "a": a_h},
            zero,
            True,
            "HV multi-lane rule (i): x(c^j1) - x(c^h) > d_s(v(c^h), a^h_min)",
        ),
        "hv.ii": Condition(
            "hv.ii",
            "hv",
            "target_behind",
            "ds",
            {"v": vF, "a": a_h},
            zero,
            True,
            "HV multi-lane rule (ii): x(c^h) - x(c^i) > d_s(v(c^i), a^h_min)",
        ),
    }


@functools.cache
def lmk() -> Protocol:
    """The paper's protocol: eqs. (5), (6), (8), Theorem 2's rule table, the HV rules and the
    lane-change protocol (i)-(iv) of Section III.B."""
    return Protocol(
        id="lmk",
        title="Liu, Ma & Kumar: provably safe mixed traffic (the paper's protocol)",
        description="As printed; ambiguous passages are resolved by named interpretations.",
        distances=paper_distances(),
        rules=dict(RULES),
        prediction=Prediction(),
        conditions=_conditions(),
    )

"""The minimal repair of Theorem 1 as a reading, d0.initial=floored (issue #13, item 4): MPC (5) as printed,
the initial condition gap >= max(D0_s, d_min - a h^2/2)."""

from __future__ import annotations

import pytest
import sympy as sp

from provesafe import claims
from provesafe.catalog import get_protocol
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.prove import run_prove
from provesafe.prove.factorsplit import linearise
from provesafe.vocabulary import SYM

PAPER = load_params("paper")
LMK = get_protocol("lmk")
INIT = Interpretation({"d0.initial": "floored"})
RK = "single.iv.follower-iv"


def test_the_mpc_keeps_the_printed_distance_and_the_start_is_floored() -> None:
    """Under d0.initial=floored the MPC (5) constraint is eq. (6) exactly; the initial condition adds the floor."""
    raw = LMK.rule_distance(RK, Interpretation())
    assert claims.constraint_distance(LMK, RK, INIT) == raw
    floor = SYM["d_min"] - SYM["a_i"] * SYM["h"] ** 2 / 2
    assert claims.initial_distance(LMK, RK, INIT) == sp.Max(raw, floor)
    # the horizon constraints of MPC (5) are the paper's; only the hypothesis changes
    assert claims.horizon_margins(LMK, RK, INIT, 3) == claims.horizon_margins(LMK, RK, Interpretation(), 3)
    bf = claims.braking_feasible(LMK, RK, INIT, 3)
    assert bf.gap_hypothesis == sp.Max(raw, floor)
    # the floor reading changes both (a stricter controller); D1_s (no D0_s) is not changed by the repair
    fl = Interpretation({"d0.sign": "floor"})
    assert claims.constraint_distance(LMK, RK, fl) == claims.initial_distance(LMK, RK, fl) != raw
    d1 = "single.iv.follower-hv"
    assert claims.initial_distance(LMK, d1, INIT) == claims.initial_distance(LMK, d1, Interpretation())


def test_linearise_rewrites_a_floor_switching_on_a_line_exactly() -> None:
    """Max(D0(u, w), floor) = floor + P * Max(0, L) on the admissible set (L linear): equal values at a point."""
    c = claims.step_invariance(LMK, RK, INIT, leader_brake="a_i").substituted(PAPER.subs("iv"))
    out = linearise(c)
    assert out is not None
    new, splits = out
    assert splits and all("switches on" in s for s in splits)
    for pt in ({SYM["v"]: sp.Rational(3), SYM["vL"]: sp.Rational(5), claims.u: sp.Rational(29, 10),
                claims.w: sp.Rational(17, 4), SYM["gap"]: sp.Rational(7)},
               {SYM["v"]: sp.Rational(6), SYM["vL"]: sp.Rational(2), claims.u: sp.Rational(59, 10),
                claims.w: sp.Rational(3, 2), SYM["gap"]: sp.Rational(9)}):
        for k in c.margins:
            assert c.margins[k].xreplace(pt) == new.margins[k].xreplace(pt)


@pytest.mark.slow
def test_invariance_under_the_minimal_repair_is_proved_by_the_line_split() -> None:
    """thm1.invariance (d0.initial=floored): the k = 0 constraint is raw, the target floored; the split decides it."""
    (o,) = run_prove(LMK, PAPER, INIT, obligations=["thm1.invariance"]).results
    assert "proved" == o.verdict.value
    assert "switches on" in o.reason


THEOREM_1_2 = ("thm1.braking-feasible", "thm1.invariance", "thm1.recursive-feasibility", "thm1.no-collision",
               "thm1.min-gap", "thm2.d1-invariance", "thm2.d1-invariance-moving", "thm2.d1-no-collision",
               "thm2.d1-min-gap", "thm2.iv-follower-distance", "thm2.iv-follows-hv", "thm1.fallback-no-collision",
               "thm1.fallback-min-gap", "thm2.fallback-no-collision", "thm2.fallback-min-gap")


@pytest.mark.slow
def test_the_minimal_repair_is_decided_on_every_theorem_1_and_2_obligation() -> None:
    """d0.initial=floored: no Theorem 1 / 2 obligation is left unknown (at the other readings' defaults)."""
    res = run_prove(LMK, PAPER, INIT, obligations=list(THEOREM_1_2))
    assert [] == [(r.id, r.reason) for r in res.results if r.verdict.value == "unknown"]

"""Known answers worked out by hand from the algebra of eqs. (5), (6), (8)."""

from __future__ import annotations

from fractions import Fraction

import pytest
import sympy as sp

from provesafe import claims
from provesafe.catalog import get_protocol
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.prove import run_prove
from provesafe.prove.decide import decide
from provesafe.prove.polytope import Linear, QPoly, Region, minimise
from provesafe.vocabulary import SYM

F = Fraction
PAPER = load_params("paper")
LMK = get_protocol("lmk")


def _box(n: int, lo: Fraction, hi: Fraction) -> Region:
    cons = []
    for i in range(n):
        e = tuple(F(1 if j == i else 0) for j in range(n))
        cons.append(Linear(e, -lo))
        cons.append(Linear(tuple(-x for x in e), hi))
    return Region(n, tuple(cons))


def test_minimise_interior_critical_point() -> None:
    """(x - 1/3)^2 + 1/7 has its exact minimum 1/7 at x = 1/3 inside [0, 1]."""
    q = QPoly(1, {(2,): F(1), (1,): F(-2, 3), (0,): F(1, 9) + F(1, 7)})
    m = minimise(q, _box(1, F(0), F(1)))
    assert m is not None
    assert (F(1, 7), (F(1, 3),)) == (m.value, m.point)


def test_minimise_saddle_on_the_boundary() -> None:
    """x*y over [-1, 1]^2 has minimum -1 at a vertex."""
    m = minimise(QPoly(2, {(1, 1): F(1)}), _box(2, F(-1), F(1)))
    assert m is not None
    assert F(-1) == m.value


def test_minimise_on_an_edge() -> None:
    """(x - y)^2 + (x + y - 3)^2 over [0, 1]^2: minimum on the edge x = 1 (or y = 1) at 1/2 + ... exactly 2."""
    q = QPoly(2, {(2, 0): F(2), (0, 2): F(2), (1, 0): F(-6), (0, 1): F(-6), (0, 0): F(9)})
    m = minimise(q, _box(2, F(0), F(1)))
    assert m is not None
    assert F(1) == m.value  # at (1, 1): 0 + 1


def test_unclipped_braking_step_margin_is_zero_for_all_parameters() -> None:
    """With no clipping, gap' - D0(v + a h, vL + a h) at gap = D0(v, vL) simplifies to 0 (symbolic params)."""
    c = claims.step_invariance(LMK, "single.iv.follower-iv", Interpretation(), leader_brake="a_i",
                               any_first_move=False)
    vL, a, h, w, gap = SYM["vL"], SYM["a_i"], SYM["h"], claims.w, SYM["gap"]
    m = c.margins["t+h"].replace(lambda e: isinstance(e, sp.Max), lambda e: e.args[1] if e.args[0] == 0 else e.args[0])
    m = m.xreplace({gap: c.gap_hypothesis, w: vL + a * h})
    assert 0 == sp.simplify(m)


def test_clipped_first_slot_loses_three_halves_a_h_squared() -> None:
    """Follower at rest, leader moving: the k=0 margin of maximal braking is 3/2 a_i h^2 = -3/2500 m."""
    c = claims.braking_feasible(LMK, "single.iv.follower-iv", Interpretation(), PAPER.horizon)
    d = decide(c.substituted(PAPER.subs("iv")))
    assert ("violated", "k=0", F(-3, 2500)) == (d.status, d.margin_label, d.margin_value)
    assert F(3, 2) * PAPER.a_i * PAPER.h ** 2 == d.margin_value
    assert F(0) == d.point["v"]


def test_d0_floor_refuted_with_margin_of_the_leader_stopping_distance() -> None:
    """D0(0, 42, -8) - (d_min - a h^2/2) = -42^2/16 - 42 h = -11067/100."""
    r = run_prove(LMK, PAPER, Interpretation({"d0.sign": "raw"}), obligations=["d0.floor"])
    (o,) = r.results
    assert ("refuted", "-11067/100", True) == (o.verdict.value, o.counterexample["margin"],
                                               o.counterexample["replayed"])


def test_platoon_tail_with_hv_behind_at_2_5_m_misses_d1_by_143_over_60000() -> None:
    """2.5 - D1(5, 5) = 1/2 - 25/48 + 3/160 - 3/10000 = -143/60000 m."""
    r = run_prove(LMK, PAPER, Interpretation(), obligations=["fig4.platoon-spacing"])
    (o,) = r.results
    assert ("refuted", "-143/60000") == (o.verdict.value, o.counterexample["margin"])


@pytest.mark.parametrize(("reading", "expected"), [("quoted", "refuted"), ("with-dmin", "proved")])
def test_ds_dominates_d0_exactly_when_ds_includes_d_min(reading: str, expected: str) -> None:
    """d_s(v, a) - D0(v, vL, a) = vL^2/(-2a) + vL h - d_min (+ d_min with-dmin): min -2 at vL = 0 when quoted."""
    r = run_prove(LMK, PAPER, Interpretation({"ds.dmin": reading, "d0.sign": "raw"}),
                  obligations=["thm3.ds-dominates-d0"])
    (o,) = r.results
    assert expected == o.verdict.value
    if expected == "refuted":
        assert "-2" == o.counterexample["margin"]


def test_lemma2_literal_bound_is_negative_and_cos_argument_not_dimensionless() -> None:
    """v_max / a_i = 42 / -8 = -21/4 s; cos(d_s / h) has an argument in m/s."""
    r = run_prove(LMK, PAPER, Interpretation({"lemma2.sign": "literal", "lemma2.cos": "literal", "lane.a": "iv"}),
                  obligations=["lemma2.condition"])
    (o,) = r.results
    assert ("refuted", "-21/4", False) == (o.verdict.value, o.counterexample["margin"], o.dims_ok)

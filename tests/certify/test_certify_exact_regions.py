"""The exact pairing of clips (``exact.paired_pieces``) and the exact region stage (``regions``): soundness of the
rule (property), a known answer only they decide, and certificates of region-certified cells re-checked."""

from __future__ import annotations

import copy
import json
from fractions import Fraction

import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from provesafe.catalog import get_protocol
from provesafe.certify import exact
from provesafe.certify.certificate import certificate as make_certificate
from provesafe.certify.certificate import check
from provesafe.certify.margins import build_problem
from provesafe.certify.regions import RegionProver
from provesafe.certify.run import certify, solve
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.verdict import Verdict

F = Fraction
x, y = sp.symbols("x y", real=True)
SMALL = {"v": (F(0), F(1, 5)), "vL": (F(0), F(1, 5))}
"""Both speeds across the 2/25 m/s at which a follower / leader braking with a_i = -8 m/s^2 stops within a slot."""

coef = st.integers(-3, 3)
point = st.fractions(min_value=-2, max_value=2, max_denominator=7)


def _poly(c: tuple[int, int, int, int]) -> sp.Expr:
    return c[0] + c[1] * x + c[2] * y + c[3] * x * y


@settings(max_examples=40, deadline=None)
@given(st.tuples(coef, coef, coef, coef), st.tuples(coef, coef, coef, coef), st.tuples(coef, coef, coef, coef),
       st.integers(-2, 2), st.sampled_from([sp.Max, sp.Min]), point, point)
def test_paired_pieces_never_exceed_the_sum(a, b, r, c, clip, px, py):
    """Every form paired_pieces gives is a lower bound of the sum at every point: 'min' forms have min <= value,
    'max' forms equal it (a pair of clips with a shared floor c, and a lone clip)."""
    sums = [_poly(r) + clip(c, _poly(a)) - clip(c, _poly(b)), _poly(r) - clip(c, _poly(b)),
            _poly(r) + clip(c, _poly(a))]
    at = {x: sp.Rational(px.numerator, px.denominator), y: sp.Rational(py.numerator, py.denominator)}
    for s in sums:
        value = s.xreplace(at)
        for kind, pieces in exact.paired_pieces(s):
            vals = [sp.expand(p).xreplace(at) for p in pieces]
            if kind == "min":
                assert min(vals) <= value
            else:
                assert max(vals) == value


def test_paired_difference_of_floored_distances_is_exact():
    """max(c, X) - max(c, Y) with X - Y >= 0: the pairing bounds it by min(0, X - Y) >= 0, exactly 0 at the
    minimum, where the natural exact interval extension (each clip bounded on its own) is negative."""
    e = sp.Max(2, x ** 2 + y) - sp.Max(2, x ** 2)
    cell = ((F(0), F(3)), (F(0), F(1)))
    assert exact.bound(e, exact.env_of(("x", "y"), cell)).lo < 0
    assert F(0) == exact.lower_bound(e, ("x", "y"), cell).lo


@pytest.fixture(scope="module")
def repaired_problem():
    return build_problem(get_protocol("lmk-repaired"), load_params("paper"), "recursive-feasibility",
                         "single.iv.follower-iv", Interpretation(), "a_i", SMALL)


def test_repaired_recursive_feasibility_is_certified_by_exact_regions(repaired_problem):
    """Known answer: lmk-repaired's induction step (any feasible first move p, any leader speed q) holds near the
    stopping speeds; only the exact region bounds decide it -- on each region the float interval bound and the
    natural exact interval bound of the margin are negative (D(u, w_lo) - D(u, w) across two floored clips)."""
    p = repaired_problem
    prover = RegionProver(p)
    box = ((F(0), F(2, 25)), (F(0), F(2, 25)), (F(0), F(1)), (F(0), F(1)))
    piece = exact.exact_case(p.margins["t+h"], p.names, box)
    assert exact.bound(piece, exact.env_of(p.names, box)).lo < 0
    assert prover.proves(box) is not None
    o = solve(p, 2, 2)
    assert Verdict.CERTIFIED == o.verdict
    assert {"exact-region"} == {c.method for c in o.cells}
    assert 0 == o.counts["unknown"] + o.counts["refuted"]


@pytest.fixture(scope="module")
def paper_cert():
    """The paper's (unrepaired) follower-hv induction step near the stopping speeds: refuted and certified cells,
    some of them certified by their region."""
    res = certify(get_protocol("lmk"), load_params("paper"), Interpretation(), claims=["recursive-feasibility"],
                  rule_keys=["single.iv.follower-hv"], cells=2, depth=2, box=SMALL, crosscheck=False,
                  keep_cells=True)
    return make_certificate(res)


SCOPE = {"claims": ["recursive-feasibility"], "rule_keys": ["single.iv.follower-hv"], "box": SMALL}


def test_region_certified_cells_recheck(paper_cert):
    """The checker re-bounds region-certified cells itself: the certificate is valid."""
    methods = {c["method"] for e in paper_cert["problems"] for c in e["cells"]}
    assert "exact-region" in methods
    res = check(json.loads(json.dumps(paper_cert)), **SCOPE)
    assert [] == res.failures and res.valid


def test_refuted_cells_relabelled_certified_are_rejected_with_regions(paper_cert):
    """Tampering: refuted cells relabelled certified (summary and verdict adjusted to match) are rejected; the
    region path never accepts a cell whose region holds a counterexample."""
    bad = copy.deepcopy(paper_cert)
    entry = next(e for e in bad["problems"] if any(c["status"] == "refuted" for c in e["cells"]))
    for c in entry["cells"]:
        if c["status"] == "refuted":
            c["status"], c["method"] = "certified", "exact-region"
    n = len(entry["cells"])
    entry["summary"]["counts"] = {"certified": n, "refuted": 0, "unknown": 0, "vacuous": 0}
    entry["verdict"] = "certified"
    res = check(bad, **SCOPE)
    assert not res.valid
    assert any("exact bound" in f for f in res.failures)

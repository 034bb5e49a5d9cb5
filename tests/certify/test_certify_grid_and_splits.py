"""The product-grid first stage, the case-split sign argument, the stall rule and the unsafe-corner variant."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from provesafe.catalog import get_protocol
from provesafe.certify import grid
from provesafe.certify.cells import CERTIFIED, REFUTED, STALL_LIMIT, UNKNOWN, uniform_edges
from provesafe.certify.certificate import certificate, check
from provesafe.certify.margins import build_problem
from provesafe.certify.run import certify, solve
from provesafe.compile import exact_function
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.verdict import Verdict

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "variants"


def fixture(name: str) -> str:
    """The path of a test-fixture variant (deliberately broken or conservative; not shipped)."""
    return str(FIXTURES / f"{name}.toml")


F = Fraction
_PLANS: dict[str, tuple] = {}


def _grid(variant: str, rule: str, n: int):
    key = f"{variant}/{rule}/{n}"
    if key not in _PLANS:
        p = build_problem(get_protocol(variant), load_params("paper"), "braking-feasible", rule, Interpretation(),
                          None, {"v": (F(0), F(3)), "vL": (F(0), F(3))})
        edges = [uniform_edges(lo, hi, n) for lo, hi in p.box]
        bounds = grid.lower_bounds(grid.plan_for(p), edges)
        fns = {k: exact_function(m, list(p.names)) for k, m in p.margins.items()}
        _PLANS[key] = (edges, bounds, fns)
    return _PLANS[key]


@settings(max_examples=30, deadline=None)
@given(st.sampled_from([("lmk", "single.iv.follower-iv"), ("lmk", "single.iv.follower-hv"),
                        (fixture("unsafe-corner"), "single.iv.follower-iv")]),
       st.integers(0, 9), st.integers(0, 9), st.fractions(0, 1, max_denominator=97),
       st.fractions(0, 1, max_denominator=97))
def test_grid_lower_bound_is_below_exact_margins(case, i, j, s, t):
    """The grid stage's lower bound of a cell is <= the exact margin at any exact point of the cell."""
    edges, bounds, fns = _grid(*case, 10)
    point = (edges[0][i] + (edges[0][i + 1] - edges[0][i]) * s, edges[1][j] + (edges[1][j + 1] - edges[1][j]) * t)
    for label, f in fns.items():
        lb = bounds[label][i, j]
        assert not np.isfinite(lb) or Fraction(float(lb)) <= f(*point)


def test_grid_certifies_the_paper_interior():
    """On the unclipped box [1, 42]^2 every cell's corner bound is exactly 0 (monotone, exact cancellation)."""
    p = build_problem(get_protocol("lmk"), load_params("paper"), "braking-feasible", "single.iv.follower-iv",
                      Interpretation(), None, {"v": (F(1), F(42)), "vL": (F(1), F(42))})
    bounds = grid.lower_bounds(grid.plan_for(p), [uniform_edges(lo, hi, 64) for lo, hi in p.box])
    worst = np.minimum.reduce(list(bounds.values()))
    assert 0.0 == float(worst.min())


@pytest.mark.slow
def test_repaired_d0_is_certified_across_the_diagonal_and_checks():
    """lmk-repaired's floored D0 switches branch on v = vL; the case-split sign argument certifies every cell
    there, and the exact certificate checker accepts it."""
    res = certify(get_protocol("lmk-repaired"), load_params("paper"), Interpretation(), claims=["braking-feasible"],
                  rule_keys=["single.iv.follower-iv"], cells=2, depth=1, crosscheck=False, keep_cells=True,
                  box={"v": (F(2), F(4)), "vL": (F(2), F(4))})
    assert [Verdict.CERTIFIED] == [r.verdict for r in res.results]
    o = next(iter(res.meta["_outcomes"].values()))
    split = [c for c in o.cells if c.method == "exact-case-split"]
    assert split
    fns = [exact_function(m, list(o.problem.names)) for m in o.problem.margins.values()]
    for c in split:  # exact margins at a lattice of points of each such cell, the diagonal included
        (a, b), (d, e) = c.bounds
        for i in range(5):
            for j in range(5):
                pt = (a + (b - a) * F(i, 4), d + (e - d) * F(j, 4))
                assert all(f(*pt) >= 0 for f in fns)
    cert = json.loads(json.dumps(certificate(res)))
    assert [] == check(cert, claims=["braking-feasible"], rule_keys=["single.iv.follower-iv"],
                       box={"v": (F(2), F(4)), "vL": (F(2), F(4))}).failures


@pytest.mark.slow
def test_stalled_cells_are_unknown_with_the_reason():
    """Cells where a curved clip keeps the margin undecided stop after STALL_LIMIT splits without progress, unknown,
    with why (a cell may make progress first, e.g. a part certified by the exact bound, and stall deeper down)."""
    p = build_problem(get_protocol("lmk-repaired"), load_params("paper"), "braking-feasible",
                      "single.iv.follower-hv", Interpretation(), None, {"v": (F(2), F(6)), "vL": (F(2), F(6))})
    o = solve(p, 2, 8)
    stalled = [c for c in o.cells if c.status == UNKNOWN and c.method.startswith("no progress in 3 splits")]
    assert stalled and all(c.stall == STALL_LIMIT == 3 and c.depth >= STALL_LIMIT for c in stalled)
    assert sum(c.depth == STALL_LIMIT for c in stalled) >= len(stalled) // 2  # most stall from the root
    assert len(o.cells) < 60  # instead of doubling along the curve to depth 8
    assert any("not split further" in n for n in o.notes)


def test_unsafe_corner_is_refuted_and_found():
    """The unsafe-corner variant is refuted; every refuted cell touches the corner near v = vL = 0 and the cells
    away from it are certified."""
    p = build_problem(get_protocol(fixture("unsafe-corner")), load_params("paper"), "braking-feasible",
                      "single.iv.follower-iv", Interpretation(), None, {"v": (F(0), F(4)), "vL": (F(0), F(4))})
    o = solve(p, 4, 2)
    assert Verdict.REFUTED == o.verdict
    refuted = [c for c in o.cells if c.status == REFUTED]
    assert refuted and all(c.bounds[0][0] + c.bounds[1][0] < 2 for c in refuted)
    assert all(c.status == CERTIFIED for c in o.cells if c.bounds[0][0] + c.bounds[1][0] >= 2)
    cex = o.counterexamples[0]
    assert Fraction(cex["state"]["v"]) + Fraction(cex["state"]["vL"]) < 2 and Fraction(cex["value"]) < 0

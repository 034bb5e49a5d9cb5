"""Soundness: every exact state inside a certified cell has exact margins >= 0."""

from __future__ import annotations

from fractions import Fraction

from hypothesis import given, settings
from hypothesis import strategies as st

from provesafe.catalog import get_protocol
from provesafe.certify.cells import CERTIFIED
from provesafe.certify.margins import build_problem
from provesafe.certify.run import solve
from provesafe.compile import exact_function
from provesafe.interpretations import Interpretation
from provesafe.params import load_params

_CACHE: dict[str, object] = {}


def _outcome():
    if "o" not in _CACHE:
        problem = build_problem(get_protocol("lmk"), load_params("paper"), "braking-feasible",
                                "single.iv.follower-hv", Interpretation(), None,
                                {"v": (Fraction(0), Fraction(3)), "vL": (Fraction(0), Fraction(3))})
        _CACHE["o"] = solve(problem, 4, 4)
    return _CACHE["o"]


@settings(max_examples=40, deadline=None)
@given(st.data())
def test_states_in_certified_cells_have_nonnegative_margins(data):
    """Random exact states in certified cells satisfy every margin exactly (replayed on the claim)."""
    o = _outcome()
    cells = [c for c in o.cells if c.status == CERTIFIED]
    cell = data.draw(st.sampled_from(cells))
    point = tuple(lo + (hi - lo) * data.draw(st.fractions(0, 1, max_denominator=997)) for lo, hi in cell.bounds)
    claim = o.problem.replay
    names = list(o.problem.names)
    state = {k: exact_function(e, names)(*point) for k, e in o.problem.state.items()}
    args = [state[s.name] for s in claim.variables]
    vnames = [s.name for s in claim.variables]
    for m in claim.margins.values():
        assert exact_function(m, vnames)(*args) >= 0

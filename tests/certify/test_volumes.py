"""The exact volume fractions of an outcome: the flint sum equals the Fraction sum of ``Cell.volume``."""

from __future__ import annotations

from fractions import Fraction

from provesafe.catalog import get_protocol
from provesafe.certify.cells import Cell
from provesafe.certify.margins import build_problem
from provesafe.certify.run import _volumes, solve
from provesafe.interpretations import Interpretation
from provesafe.params import load_params


def test_flint_volumes_equal_the_fraction_sum_of_a_real_outcome():
    problem = build_problem(get_protocol("lmk"), load_params("paper"), "braking-feasible", "single.iv.follower-iv",
                            Interpretation.parse("lead.index=hold"), None, None)
    o = solve(problem, 8, 3)
    counts = {s: 0 for s in o.counts}
    got = _volumes(o.cells, counts)
    want: dict[str, Fraction] = {s: Fraction(0) for s in o.counts}
    for c in o.cells:
        want[c.status] += c.volume()
    assert got == want and counts == o.counts
    assert sum(got.values()) == Fraction(42) ** 2  # the cells tile the box [0, 42]^2
    assert len({s for s, n in counts.items() if n}) >= 2  # a mixed outcome, not a trivial sum


def test_volumes_of_hand_cells():
    cells = [Cell(((Fraction(0), Fraction(1, 3)), (Fraction(1), Fraction(2))), (0, 0), status="certified"),
             Cell(((Fraction(1, 3), Fraction(1)), (Fraction(1), Fraction(2))), (0, 0), status="refuted")]
    counts = {"certified": 0, "refuted": 0, "unknown": 0}
    assert {"certified": Fraction(1, 3), "refuted": Fraction(2, 3), "unknown": Fraction(0)} == _volumes(cells, counts)
    assert {"certified": 1, "refuted": 1, "unknown": 0} == counts

"""Known answers: a safe variant, a variant with a margin exactly zero on a line, the paper's corner."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

from provesafe.catalog import get_protocol
from provesafe.certify.margins import build_problem
from provesafe.certify.run import solve
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.verdict import Verdict

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "variants"


def fixture(name: str) -> str:
    """The path of a test-fixture variant (deliberately broken or conservative; not shipped)."""
    return str(FIXTURES / f"{name}.toml")


F = Fraction


def _solve(variant: str, box: dict[str, tuple[Fraction, Fraction]] | None, cells: int = 4, depth: int = 4,
           claim: str = "braking-feasible", leader: str | None = None):
    problem = build_problem(get_protocol(variant), load_params("paper"), claim, "single.iv.follower-iv",
                            Interpretation(), leader, box)
    return solve(problem, cells, depth)


def test_zero_on_a_line_is_certified():
    """Margins exactly zero on the diagonal v = vL are certified, with worst exact margin 0."""
    o = _solve(fixture("zero-line"), {"v": (F(1), F(9)), "vL": (F(1), F(9))})
    assert Verdict.CERTIFIED == o.verdict
    assert o.worst is not None and "0" == o.worst["value"]


def test_safe_variant_is_certified():
    """Keeping the stopping distance d_s + d_min certifies braking feasibility near the origin."""
    o = _solve(fixture("safe-ds"), {"v": (F(0), F(2)), "vL": (F(0), F(2))})
    assert Verdict.CERTIFIED == o.verdict
    assert 0 == o.counts["unknown"] + o.counts["refuted"]


def test_paper_corner_is_refuted_and_found():
    """The paper's D0: a stopped follower behind a moving leader is refuted near v = 0."""
    o = _solve("lmk", {"v": (F(0), F(2)), "vL": (F(0), F(2))})
    assert Verdict.REFUTED == o.verdict
    cex = o.counterexamples[0]
    assert Fraction(cex["state"]["v"]) < Fraction(4, 5)
    assert Fraction(cex["value"]) < 0
    # the k = 0 loss of a stopped follower is 3/2 a_i h^2 = -3/2500 m per slot
    assert o.worst is not None and Fraction(o.worst["value"]) <= Fraction(-3, 2500)


def test_paper_interior_is_certified():
    """Away from the clipped speeds the paper's braking margins are exactly zero: certified."""
    o = _solve("lmk", {"v": (F(1), F(42)), "vL": (F(1), F(42))})
    assert Verdict.CERTIFIED == o.verdict


def test_hold_prediction_is_unsound():
    """lead.index = hold predicts a leader that brakes once and holds: unsound for a braking leader."""
    problem = build_problem(get_protocol("lmk"), load_params("paper"), "prediction-sound", "single.iv.follower-iv",
                            Interpretation({"lead.index": "hold"}), "a_i")
    o = solve(problem, 4, 3)
    assert Verdict.REFUTED == o.verdict

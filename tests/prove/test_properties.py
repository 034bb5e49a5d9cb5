"""Random exact states inside a proved obligation's hypothesis have non-negative margins."""

from __future__ import annotations

from fractions import Fraction

from hypothesis import given
from hypothesis import strategies as st

from provesafe.catalog import get_protocol
from provesafe.compile import exact_function
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.prove import run_prove
from provesafe.prove.obligations import SPECS

PAPER = load_params("paper")
LMK = get_protocol("lmk")
FLOOR = Interpretation({"d0.sign": "floor", "lead.clip": "clip", "lead.index": "recursive"})
VMAX = PAPER.iv.v_max
H = PAPER.h


def _part(oid: str, index: int):
    parts = SPECS[oid].build(LMK, PAPER, FLOOR)  # type: ignore[misc]
    return parts[index].claim.substituted(PAPER.subs("iv"))


RESULT = run_prove(LMK, PAPER, FLOOR, obligations=["thm1.invariance"])
STEP = _part("thm1.invariance", 0)  # maximal-braking step
NAMES = [str(s) for s in STEP.variables]
HYP = exact_function(STEP.gap_hypothesis, ["v", "vL"])
MARGIN = exact_function(STEP.margins["t+h"], NAMES)

speeds = st.fractions(min_value=0, max_value=VMAX, max_denominator=10**4)
unit = st.fractions(min_value=0, max_value=1, max_denominator=10**4)
slack = st.fractions(min_value=0, max_value=5, max_denominator=10**4)


def test_obligation_is_proved_under_the_floor_reading() -> None:
    """The property below is about a proved obligation."""
    assert ["proved"] == [r.verdict.value for r in RESULT.results]


@given(speeds, speeds, unit, slack)
def test_braking_step_margin_nonnegative_inside_hypothesis(v: Fraction, vL: Fraction, t: Fraction,
                                                           extra: Fraction) -> None:
    """Any admissible leader speed and any gap >= D0 keep gap' >= D0(u, w) after maximal braking."""
    lo = max(Fraction(0), vL + PAPER.a_i * H)
    hi = min(VMAX, vL + PAPER.iv.a_max * H)
    w = lo + t * (hi - lo)
    gap = max(Fraction(HYP(v, vL)), Fraction(1, 10**6)) + extra
    point = {"v": v, "vL": vL, "gap": gap, "w": w}
    assert MARGIN(*(point[n] for n in NAMES)) >= 0

"""prove/trajectory.Horizon: the compiled straight-line program and the step-by-step loop give the same exact
worst margin of MPC (5)'s maximal-braking plan (the program is a speed-up only)."""

from __future__ import annotations

from fractions import Fraction

from hypothesis import given, settings
from hypothesis import strategies as st

from provesafe.catalog import get_protocol
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.prove.trajectory import Horizon

PARAMS = load_params("paper")
HORIZONS = [Horizon(get_protocol(p), Interpretation(i), PARAMS, rk) for p, i, rk in (
    ("lmk", {}, "single.iv.follower-iv"),
    ("lmk", {"lead.index": "hold", "lead.clip": "none", "d0.sign": "floor"}, "single.iv.follower-iv"),
    ("lmk-repaired", {}, "single.iv.follower-hv"))]
speeds = st.fractions(min_value=0, max_value=42, max_denominator=400)


def test_every_horizon_compiles() -> None:
    assert all(hz._program is not None for hz in HORIZONS)


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(range(len(HORIZONS))), speeds, speeds,
       st.fractions(min_value=-1, max_value=100, max_denominator=1000))
def test_the_program_and_the_loop_agree(i: int, u0: Fraction, vL: Fraction, gap: Fraction) -> None:
    hz = HORIZONS[i]
    assert hz._worst_loop(u0, vL, gap) == hz._program.minimum(u0, vL, gap)

"""The certify replay gives the same exact records on its python-flint programs as on the Fraction closures."""

from __future__ import annotations

from fractions import Fraction

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from provesafe.catalog import get_protocol
from provesafe.certify.margins import build_problem
from provesafe.certify.replay import Replayer
from provesafe.interpretations import Interpretation
from provesafe.params import load_params

CASES = [("braking-feasible", "single.iv.follower-iv", "lead.index=shifted,lead.clip=none", None),
         ("braking-feasible", "single.iv.follower-hv", "lead.index=recursive", None),
         ("recursive-feasibility", "single.iv.follower-iv", "lead.index=hold", "a_i"),
         ("prediction-sound", "multi.iv.leader-hv", "lead.clip=none", "a_h")]
_CACHE: dict[tuple[str, str, str, str | None], tuple[Replayer, Replayer, tuple[tuple[Fraction, Fraction], ...]]] = {}


def _pair(case: tuple[str, str, str, str | None]) -> tuple[Replayer, Replayer, tuple[tuple[Fraction, Fraction], ...]]:
    if case not in _CACHE:
        claim, rule, reading, leader = case
        problem = build_problem(get_protocol("lmk"), load_params("paper"), claim, rule,
                                Interpretation.parse(reading), leader, None)
        fast = Replayer(problem)
        slow = Replayer(problem)
        slow._state_batch = None  # the Fraction closures
        _CACHE[case] = (fast, slow, problem.box)
    return _CACHE[case]


def test_the_fast_path_is_taken_for_the_paper_claims():
    for case in CASES:
        fast, _, _ = _pair(case)
        assert fast._state_batch is not None and fast._claim_batch is not None, case


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[0]}/{c[1]}")
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_batched_and_closure_replays_agree(case, data):
    fast, slow, box = _pair(case)
    point = tuple(lo + (hi - lo) * data.draw(st.fractions(0, 1, max_denominator=50)) for lo, hi in box)
    for label in fast.margins:
        assert fast(point, label) == slow(point, label)


def test_a_known_counterexample_replays_on_both_paths():
    """lead.index=shifted: braking-feasible fails at v=0, vL=0 at the rule distance (the report's k=9 row)."""
    fast, slow, box = _pair(CASES[0])
    at_rest = tuple(Fraction(0) for _ in box)
    hits = [(lab, fast(at_rest, lab)) for lab in fast.margins]
    hits = [(lab, r) for lab, r in hits if r is not None]
    assert hits, "the shifted reading's counterexample at rest did not replay"
    for lab, r in hits:
        assert r == slow(at_rest, lab)
        assert Fraction(r["value"]) < 0

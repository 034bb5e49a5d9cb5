"""Pinned verdicts and exact counterexamples of `provesafe prove` on the paper's parameters.

Recorded from the engine before its speed-up (exact Fractions, no caches): the caches, the flint
arithmetic and the worker processes must not change a verdict, a reason or a number.
"""

from __future__ import annotations

import pytest

from provesafe.catalog import get_protocol
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.prove import run_prove

PAPER = load_params("paper")
LMK = get_protocol("lmk")
DEFAULT = Interpretation()


def _one(oid: str, reading: Interpretation = DEFAULT):
    (r,) = run_prove(LMK, PAPER, reading, obligations=[oid]).results
    return r


def test_braking_feasible_default_reading_refuted_at_rest() -> None:
    """Maximal braking misses the k=0 constraint by 3/2 a_i h^2 with the follower at rest."""
    r = _one("thm1.braking-feasible")
    cx = r.counterexample
    assert ("refuted", "-3/2500", {"v": "0", "vL": "2/25", "gap": "2499/1250"}, True) == (
        r.verdict.value, cx["margin"], cx["state"], cx["replayed"])


def test_recursive_feasibility_default_reading_refuted() -> None:
    """Feasible at t, infeasible at t+h: the exhibited state and the exact margin at t+h."""
    r = _one("thm1.recursive-feasibility")
    cx = r.counterexample
    assert ("refuted", "-3/2500", {"v": "0", "vL": "22/25", "gap": "1222/625"}) == (
        r.verdict.value, cx["margin"], cx["state"])


def test_iv_follows_hv_ds_default_reading_proved_on_505_pieces() -> None:
    """thm3.iv-follows-hv-ds: both steps on 2 pieces, maximal braking on 505 pieces, exact minimum 0."""
    r = _one("thm3.iv-follows-hv-ds")
    parts = [(p["status"], p["pieces"], p["minimum"]) for p in r.evidence["parts"]]
    assert "proved" == r.verdict.value
    assert [("proved", 2, "0"), ("proved", 2, "0"), ("proved", 505, "0")] == parts


def test_no_collision_proved_in_every_reading() -> None:
    """thm1.no-collision is proved in all 30 readings (18, and 12 with d0.initial=floored, the minimal repair, which
    adds nothing to d0.sign=floor); the default reading's exact minimum is 5001/2500 m."""
    res = run_prove(LMK, PAPER, obligations=["thm1.no-collision"]).results
    assert 30 == len(res)
    assert {"proved"} == {r.verdict.value for r in res}
    parts = [(p["status"], p["pieces"], p["minimum"]) for p in res[0].evidence["parts"]]
    assert [("proved", 2, "5001/2500"), ("proved", 2, "5001/2500")] == parts


@pytest.mark.slow
def test_two_workers_give_the_same_results() -> None:
    """Worker processes change nothing but the timings."""
    ids = ["d0.floor", "thm1.invariance", "hv.rule-no-collision", "fig4.platoon-spacing"]
    one = run_prove(LMK, PAPER, obligations=ids).to_dict()
    two = run_prove(LMK, PAPER, obligations=ids, jobs=2).to_dict()
    for d in (one, two):
        d["meta"].pop("seconds")
        for ob in d["obligations"]:
            ob.pop("seconds")
    assert one == two

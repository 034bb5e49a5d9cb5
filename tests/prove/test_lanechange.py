"""Lemma 1 and Theorem 4 as obligations (``provesafe.prove.lanechange``): known answers on the paper's protocol,
and every lane-change condition and HV multi-lane rule item matters (a variant weakening it is refuted)."""

from __future__ import annotations

from dataclasses import replace
from fractions import Fraction as F
from pathlib import Path

import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from provesafe.catalog import get_protocol
from provesafe.claims import lane_change, lane_pairs
from provesafe.compile import to_fraction
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.prove.engine import build_parts, obligation_results
from provesafe.prove.obligations import SPECS
from provesafe.verdict import Verdict

ROOT = Path(__file__).resolve().parents[1] / "fixtures" / "variants"
LMK = get_protocol("lmk")
PAPER = load_params("paper")
PAPER3 = replace(PAPER, horizon=3)
"""The paper's parameters with a horizon of 3 slots (the same verdicts, a faster decision)."""

LANE_CHANGE_IDS = ("lanechange.cj", "lanechange.cl", "lanechange.yield", "lanechange.yield-entry",
                   "lanechange.hv-change", "lanechange.hv-behind", "lanechange.hv-follows-iv", "lanechange.completion")

# protocol item -> (broken variant, obligation, a reading where the paper's item is proved, refuting part)
ITEMS = {
    "iv.i": ("broken-lc-iv-i", "lanechange.cj", "d0.sign=floor", "start: condition (i)"),
    "iv.ii": ("broken-lc-iv-ii", "lanechange.cl", "default", "start: condition (ii)"),
    "iv.iii": ("broken-lc-iv-iii", "lanechange.cl", "default", "join: condition (iii)"),
    "iv.iv": ("broken-lc-iv-iv", "lanechange.hv-behind", "lane.a=hv,multi.hv-distance=ds", "invariant"),
    "hv.i": ("broken-lc-hv-i", "lanechange.hv-change", "multi.hv-distance=ds", "start: the HV rule's (i)"),
    "hv.ii": ("broken-lc-hv-ii", "lanechange.hv-change", "multi.hv-distance=ds", "behind: the HV rule's (ii)"),
    "multi.iv.yield": ("broken-lc-yield-d0", "lanechange.yield", "lead.accel=hardest", "step: maximal braking"),
    "multi.hv.processing": ("broken-lc-hv-processing-d0", "lanechange.hv-change", "multi.hv-distance=ds",
                            "step: braking keeps the processing row"),
}


def _one(oid: str, protocol, params, reading: str):  # type: ignore[no-untyped-def]
    results = obligation_results(oid, protocol, params, Interpretation.parse(reading))
    assert 1 == len(results)
    return results[0]


def _refuting_parts(result) -> list[str]:  # type: ignore[no-untyped-def]
    return [p["part"] for p in result.evidence["parts"] if p["status"] == "refuted" and p["role"] != "prove"]


def test_the_obligations_are_registered() -> None:
    """Every lane-change obligation is in SPECS with its source and readings."""
    for oid in LANE_CHANGE_IDS:
        spec = SPECS[oid]
        assert spec.build is not None and spec.source and spec.deps


@pytest.mark.parametrize("item", sorted(ITEMS))
def test_each_item_matters(item: str) -> None:
    """Weakening one lane-change condition or HV multi-lane rule item is refuted (counterexample replayed exactly)
    by the obligation that proves the paper's item on the same reading."""
    variant, oid, reading, part = ITEMS[item]
    paper = _one(oid, LMK, PAPER3, reading)
    assert Verdict.PROVED == paper.verdict, paper.reason
    broken = _one(oid, get_protocol(str(ROOT / f"{variant}.toml")), PAPER3, reading)
    assert Verdict.REFUTED == broken.verdict
    assert any(p.startswith(part) for p in _refuting_parts(broken)), _refuting_parts(broken)
    assert broken.counterexample is not None and broken.counterexample["replayed"]


def test_every_condition_and_hv_row_has_a_broken_variant() -> None:
    """The table covers every gating condition of both classes, the yield row and the HV processing row."""
    covered = set(ITEMS)
    assert set(lane_change.gating_conditions(LMK, "iv")) | set(lane_change.gating_conditions(LMK, "hv")) <= covered
    assert {"multi.iv.yield", "multi.hv.processing"} <= covered


# -- known answers on the paper's protocol ---------------------------------------------------------------

def _part(oid: str, name: str, params=PAPER, reading: str = "default"):  # type: ignore[no-untyped-def]
    parts = build_parts(SPECS[oid], LMK, params, Interpretation.parse(reading))
    return next(p for p in parts if p.name.startswith(name))


def test_hv_light_beside_an_iv_refutes_the_yield_row() -> None:
    """An HV switching its light on right beside an IV (both at 20 m/s, gap 0) leaves the IV's yield row
    d_s(v, a_h) unreachable: with both braking alike the k=0 margin is -d_s(20 - 6/100, -6) = -100/3 m exactly."""
    result = _one("lanechange.yield-entry", LMK, PAPER3, "default")
    assert Verdict.REFUTED == result.verdict
    assert result.reason.startswith("entry: an HV switches its light on")
    light = _part("lanechange.yield-entry", "entry: an HV switches its light on")
    rr = light.replay({"v": F(20), "vL": F(20), "gap": F(0)})
    assert rr.violated and rr.admissible
    assert F(-100, 3) == rr.margin


def test_lane_change_start_puts_the_follower_into_yield_too_late() -> None:
    """Condition (iii) at the start does not give the IV behind its yield row one slot later, on either reading
    of lane.a (a_i: d_s(v, a_i) < d_s(v, a_h); a_h: the slot of motion before C^Yield sees the change)."""
    for reading in ("lane.a=iv", "lane.a=hv"):
        result = _one("lanechange.yield-entry", LMK, PAPER3, reading)
        assert any(p.startswith("entry: an IV starts its lane change") for p in _refuting_parts(result)), reading


def test_iv_hv_behind_literal_collides() -> None:
    """multi.iv-hv-behind=literal: an IV followed by an HV keeps the leader's row and may brake with a^i_min; from
    the HV's row (both at 42 m/s, 20003/10000 m apart) both braking to rest collide at slot 141 by 19/10000 m -- the
    hunter's finding of issue 14, here from the obligation itself."""
    result = _one("lanechange.hv-follows-iv", LMK, PAPER, "default")
    assert Verdict.REFUTED == result.verdict
    cx = result.counterexample
    assert cx is not None and cx["replayed"]
    assert {"v": "42", "vL": "42", "gap": "20003/10000"} == cx["state"]
    assert "collision at slot 141 (gap - threshold = -19/10000)" in cx["replay"]["detail"]


def test_iv_hv_behind_d1_is_safe_where_d0_has_its_floor() -> None:
    """With Theorem 2 (ii) applied in multi-lane traffic (d1) the IV brakes with a^h_min and the HV's row holds."""
    result = _one("lanechange.hv-follows-iv", LMK, PAPER3, "multi.iv-hv-behind=d1,d0.sign=floor")
    assert Verdict.PROVED == result.verdict, result.reason


def test_completion_with_lane_a_iv_leaves_the_iv_too_close_to_an_hv() -> None:
    """A lane-changing IV that kept d_s(v, a^i_min) to an HV (its c^l) owes it d_s(v, a^h_min) once it is free: at
    42 m/s the deficit is 42^2 (1/12 - 1/16) + (8 - 6) 10^-4 / 2 = 367499/10000 m."""
    part = _part("lanechange.completion", "the lane-changing IV behind an HV")
    rr = part.replay({"v": F(42), "vL": F(0)})
    assert rr.violated
    assert F(-367499, 10000) == rr.margin
    assert not _part("lanechange.completion", "the lane-changing IV behind an HV", reading="lane.a=hv").replay(
        {"v": F(42), "vL": F(0)}).violated


def test_lemma1_cl_holds_on_every_reading() -> None:
    """Conditions (ii) and (iii) and the c^l rows of MPC (15) (x_t(c^l) held fixed) are right on every reading."""
    results = obligation_results("lanechange.cl", LMK, PAPER3)
    assert len(results) >= 2
    assert all(Verdict.PROVED == r.verdict for r in results), [r.reason for r in results]


def test_hv_behind_change_is_not_refuted_by_its_superset_part() -> None:
    """The completion part quantifies over a superset (the IV's along-lane travel taken as 0): violated on the
    default reading, it leaves the obligation unknown, never refuted."""
    result = _one("lanechange.hv-behind", LMK, PAPER3, "default")
    assert Verdict.UNKNOWN == result.verdict
    assert "completion" in result.reason


@settings(max_examples=40)
@given(st.integers(0, 4200), st.sampled_from([F(-8), F(-6), F(-1, 2)]))
def test_stopping_travel_bounds_enclose_the_exact_sum(speed_cm: int, a: F) -> None:
    """h sum_k max(0, v + k a h) lies within ``stopping_travel_bounds`` (exact, at the paper's h)."""
    h, v = PAPER.h, F(speed_cm, 100)
    total, s = F(0), v
    while s > 0:
        s = max(F(0), s + a * h)
        total += s * h
    low = v ** 2 / (-2 * a) - v * h / 2
    assert low <= total <= low - a * h ** 2 / 8
    lo_e, hi_e = lane_pairs.stopping_travel_bounds(lane_pairs.v, lane_pairs.SYM["a"])
    sub = {lane_pairs.v: _q(v), lane_pairs.SYM["a"]: _q(a), lane_pairs.h: _q(h)}
    assert low == to_fraction(lo_e.xreplace(sub))
    assert low - a * h ** 2 / 8 == to_fraction(hi_e.xreplace(sub))


def _q(x: F) -> sp.Rational:
    return sp.Rational(x.numerator, x.denominator)


@pytest.mark.slow
@pytest.mark.parametrize("item", sorted(ITEMS))
def test_each_item_matters_at_the_paper_horizon(item: str) -> None:
    """As ``test_each_item_matters`` with the paper's horizon (N = 10)."""
    variant, oid, reading, part = ITEMS[item]
    assert Verdict.PROVED == _one(oid, LMK, PAPER, reading).verdict
    broken = _one(oid, get_protocol(str(ROOT / f"{variant}.toml")), PAPER, reading)
    assert Verdict.REFUTED == broken.verdict
    assert any(p.startswith(part) for p in _refuting_parts(broken))

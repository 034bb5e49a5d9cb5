"""Safety-related sets (eqs. (9)-(14)) against a brute-force reading of the set definitions."""

from __future__ import annotations

from fractions import Fraction as F

from hypothesis import given, settings
from hypothesis import strategies as st

from provesafe.catalog import get_protocol
from provesafe.params import load_params
from provesafe.sim.lanechange import LaneView, lane_change_conditions, safety_sets

vehicle = st.tuples(st.integers(0, 60), st.sampled_from([1, 0, -1]), st.sampled_from([1, 0, -1, None]),
                    st.sampled_from(["free", "wait", "processing"]), st.sampled_from(["iv", "hv"]))


def brute(view: LaneView, i: int) -> dict[str, set[int]]:
    n = len(view.x)
    out: dict[str, set[int]] = {k: set() for k in ("i1", "i2", "h+", "i-", "h-", "y")}
    b_i, a_i = view.beta[i], view.alpha[i]
    for j in range(n):
        if j == i:
            continue
        ahead, behind = view.x[i] <= view.x[j], view.x[i] >= view.x[j]
        isiv = view.cls[j] == "iv"
        if isiv and ahead and view.beta[j] in (b_i, a_i) and view.state[j] == "free":
            out["i1"].add(j)
        if isiv and ahead and (view.alpha[j] in (b_i, a_i) or view.beta[j] in (b_i, a_i)) \
                and view.state[j] in ("wait", "processing"):
            out["i2"].add(j)
        if not isiv and ahead:
            out["h+"].add(j)
        if isiv and behind and (view.beta[j] in (b_i, a_i) or (view.alpha[j] in (b_i, a_i)
                                                                and view.state[j] == "processing")):
            out["i-"].add(j)
        if not isiv and behind:
            out["h-"].add(j)
        if ahead and (view.beta[j] == b_i or view.alpha[j] == b_i) and view.state[j] == "processing":
            out["y"].add(j)
    return out


@settings(max_examples=60, deadline=None)
@given(st.lists(vehicle, min_size=1, max_size=7), st.data())
def test_safety_sets_match_brute_force(vehicles, data):
    """Every set equals its definition evaluated pair by pair."""
    view = LaneView([F(v[0]) for v in vehicles], [v[1] for v in vehicles],
                    [v[1] if v[2] is None else v[2] for v in vehicles], [v[3] for v in vehicles],
                    [v[4] for v in vehicles])
    i = data.draw(st.integers(0, len(vehicles) - 1))
    got = safety_sets(view, i)
    want = brute(view, i)
    assert want["i1"] == set(got.plus_i1)
    assert want["i2"] == set(got.plus_i2)
    assert want["h+"] == set(got.plus_h)
    assert want["i-"] == set(got.minus_i)
    assert want["h-"] == set(got.minus_h)
    assert want["y"] == set(got.yield_)


def test_conditions_use_the_protocol_distances():
    """An IV 50 m behind a free IV, an HV 300 m behind meets (i)-(iv); a close HV behind breaks (iv)."""
    protocol, params = get_protocol("lmk"), load_params("paper")
    view = LaneView([F(100), F(150), F(-200)], [0, 0, 1], [1, 0, 1], ["wait", "free", "free"], ["iv", "iv", "hv"])
    res = {c.id: c for c in lane_change_conditions(protocol, None, params, view, [F(10), F(10), F(10)], 0, T=F(2))}
    assert all(c.holds for c in res.values())
    view2 = LaneView([F(100), F(150), F(90)], [0, 0, 1], [1, 0, 1], ["wait", "free", "free"], ["iv", "iv", "hv"])
    res2 = {c.id: c for c in lane_change_conditions(protocol, None, params, view2, [F(10), F(10), F(10)], 0, T=F(2))}
    assert not res2["iv.iv"].holds

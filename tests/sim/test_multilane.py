"""The multi-lane engine: FSM gating vs the independent monitor, safety sets, HV hook, Lemma 2's T."""

from __future__ import annotations

import dataclasses
from fractions import Fraction as F

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from provesafe.ball import Ball
from provesafe.catalog import get_protocol
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.sim import Scenario, Segment, VehicleSpec, run
from provesafe.sim.lanechange import (
    LaneView,
    audit_lane_changes,
    hv_conditions,
    lane_change_conditions,
    lemma2_time,
    safety_sets,
)

PROTOCOL = get_protocol("lmk")
PARAMS = load_params("paper")


def world(*specs, steps=150, **kw):
    return Scenario("ml", tuple(VehicleSpec(*s) for s in specs), steps, **kw)


def test_lane_change_starts_only_when_the_monitor_agrees():
    """Every wait -> processing start in a run passes the independent re-check of (i)-(iv)."""
    sc = world(("iv", F(40), F(10), 0, 1, 0), ("iv", F(10), F(10), 1), ("iv", F(0), F(10), 0), steps=120)
    trace = run(sc, PROTOCOL, PARAMS)
    audit = audit_lane_changes(trace, PROTOCOL, PARAMS)
    assert [1] == [len(audit)]
    assert all(c.holds for c in audit)
    assert [(0, 1)] == [(c.vehicle, c.step) for c in audit]
    assert "lane-change" not in {v.property for v in trace.violations}


def test_monitor_catches_a_forged_start():
    """A start injected where (ii) fails is reported by the monitor (it can fail)."""
    sc = world(("iv", F(0), F(10), 0, 1, 0), ("hv", F(3), F(10), 1), steps=3)
    trace = run(sc, PROTOCOL, PARAMS)
    assert all(s == "wait" for s in trace.fsm[:, 0])  # the engine keeps it waiting
    forged = dataclasses.replace(trace, fsm=trace.fsm.copy())
    forged.fsm[2, 0] = "processing"
    bad = audit_lane_changes(forged, PROTOCOL, PARAMS)
    assert [False] == [c.holds for c in bad]
    assert bad[0].margins["iv.ii"] < 0


def test_ivs_abreast_with_the_same_target_block_each_other():
    """Two waiting IVs at equal x aiming for the same lane are each in the other's C+_I2: (ii) fails for both."""
    sc = world(("iv", F(20), F(10), 1, 0, 0), ("iv", F(20), F(10), -1, 0, 0), steps=100)
    trace = run(sc, PROTOCOL, PARAMS)
    assert [0, 1] == trace.meta["still_waiting"]
    assert {"iv.ii"} == set(trace.meta["blocked"]["0"])


def test_hv_turn_light_abreast_makes_the_following_mpc_infeasible():
    """An HV switching its light on beside an IV enters the IV's C^Yield at gap 0: MPC (5) with d_s is infeasible."""
    sc = world(("hv", F(20), F(10), 0, 1, 0), ("iv", F(20), F(10), 1), steps=5)
    trace = run(sc, PROTOCOL, PARAMS)
    assert "multi.iv.yield" in trace.meta["rule_keys"][1]
    assert "mpc-infeasible" in {v.property for v in trace.violations}


def test_adversarial_hv_policy_is_called_and_kept_inside_its_rule():
    """An HV policy asking for a_max is clipped to the largest speed the multi-lane HV rule allows."""
    seen = []

    def greedy(ctx):
        seen.append(ctx)
        return 4

    sc = world(("iv", F(12), F(10), 0), ("hv", F(0), F(10), 0), ("iv", F(30), F(10), 1), steps=60)
    trace = run(sc, PROTOCOL, PARAMS, hv_policy=greedy)
    with_rule = [c for c in seen if c.rule_upper is not None and c.vehicle == 1]
    assert with_rule
    for c in with_rule:
        assert trace.v[c.step + 1, 1] <= c.rule_upper + 1e-12
    assert "collision" not in {v.property for v in trace.violations}


def test_exact_replay_encloses_the_turning_pose():
    """The exact replay stays in Fractions until a processing vehicle turns, then carries its pose as balls."""
    sc = world(("iv", F(0), F(10), 0, 1, 0), steps=20)
    exact = run(sc, PROTOCOL, PARAMS, exact=True)
    flt = run(sc, PROTOCOL, PARAMS)
    assert exact.exact
    assert 20 == exact.meta["exact_until"]
    assert 2 == exact.meta["interval_from"]
    assert exact.meta["undecided"] is None
    assert 21 == len(exact.x)
    assert ["wait", "processing"] == [str(s) for s in exact.fsm[:2, 0]]
    assert all(isinstance(x, F) for x in exact.x[:2, 0])
    assert all(isinstance(x, Ball) for x in exact.x[2:, 0])
    assert all(isinstance(t, F) for t in exact.theta[:, 0])  # a rational turn rate keeps theta rational
    for k in range(21):
        x, y = exact.x[k, 0], exact.y[k, 0]
        if isinstance(x, Ball):
            assert x.lower <= F(float(flt.x[k, 0])) + F(1, 10**9) and F(float(flt.x[k, 0])) - F(1, 10**9) <= x.upper
            assert x.width < 1e-60 and y.width < 1e-60


def test_exact_replay_agrees_with_the_float_run():
    """The exact replay's positions and violations are the float run's (to 1e-9 m), over the whole run."""
    sc = world(("hv", F(20), F(10), 0, 1, 3), ("iv", F(21, 2), F(10), 1), ("iv", F(0), F(12), 1),
               ("iv", F(40), F(10), 1), steps=60, iv_choice="max-feasible",
               leader={1: (Segment(F(-8), 30),)})
    flt = run(sc, PROTOCOL, PARAMS)
    exact = run(sc, PROTOCOL, PARAMS, exact=True)
    assert sc.steps == exact.meta["exact_until"]
    assert exact.meta["interval_from"] is not None
    diff = np.abs(np.asarray(flt.x, float) - np.asarray(exact.x, float)).max()
    assert diff <= 1e-9
    float_props = sorted({(v.property, v.step, v.vehicle) for v in flt.violations})
    exact_props = sorted({(v.property, v.step, v.vehicle) for v in exact.violations})
    assert float_props == exact_props
    assert "mpc-infeasible" in {p for p, _, _ in exact_props}
    assert all(isinstance(v.margin, F | Ball) for v in exact.violations)


def test_hv_audit_checks_the_nearest_vehicle_behind():
    """The lane-change audit checks an HV's (ii) against c^i, the nearest vehicle behind in the target lane,
    as the rule defines it: a fast vehicle further back (which would fail (ii)) is not c^i."""
    from provesafe.sim.lanechange import _audit_hv, _rhs, hv_in_target

    X = [F(100), F(80), F(0)]  # the HV, c^i 20 m behind at 10 m/s, a vehicle 100 m behind at 42 m/s
    V = [F(10), F(10), F(42)]
    m = _audit_hv(PROTOCOL, Interpretation(), PARAMS, X, V, [0, 1, 1], 1, 0,
                  hv_in_target(PROTOCOL, [0, 1, 1], None, None, 1))
    near = F(20) - _rhs(PROTOCOL, Interpretation(), PARAMS, "hv.ii", vF=F(10))
    far = F(100) - _rhs(PROTOCOL, Interpretation(), PARAMS, "hv.ii", vF=F(42))
    assert far < 0 < near
    assert near == m["hv.ii"]


def test_lemma2_literal_time_is_negative():
    """T = v/a_min is -1.25 s at 10 m/s; (iv)'s right-hand side drops from 163.2 m to 58.2 m with it."""
    lit = lemma2_time(PROTOCOL, None, PARAMS, F(10))
    mag = lemma2_time(PROTOCOL, Interpretation({"lemma2.sign": "magnitude"}), PARAMS, F(10))
    assert F(-5, 4) == lit.T
    assert F(5, 4) == mag.T
    assert not lit.hyp_width  # d_s(10, -8) = 6.35 m < 3 W / sqrt 2 = 7.85 m: Lemma 2 does not apply
    view = LaneView([F(100), F(100) - F(60)], [0, 1], [1, 1], ["wait", "free"], ["iv", "hv"])
    res = {c.id: c for c in lane_change_conditions(PROTOCOL, None, PARAMS, view, [F(10), F(10)], 0, T=lit.T)}
    res_m = {c.id: c for c in lane_change_conditions(PROTOCOL, None, PARAMS, view, [F(10), F(10)], 0, T=mag.T)}
    assert res["iv.iv"].holds
    assert not res_m["iv.iv"].holds
    assert F(60) - (42 * F(-5, 4) + F(441, 4) + F(42, 100) + F(4, 10000)) == res["iv.iv"].margin


vehicle = st.tuples(st.integers(0, 60), st.sampled_from([1, 0, -1]), st.sampled_from([1, 0, -1, None]),
                    st.sampled_from(["free", "wait", "processing"]), st.sampled_from(["iv", "hv"]),
                    st.integers(0, 30))


def ds(v, a):
    return v * v / (-2 * a) + v * F(1, 100) - a * F(1, 10000) / 2


def d0(v, vL, a):
    return (v * v - vL * vL) / (-2 * a) + (v - vL) * F(1, 100) - a * F(1, 10000) / 2 + 2


@settings(max_examples=60, deadline=None)
@given(st.lists(vehicle, min_size=2, max_size=6), st.data())
def test_conditions_match_a_hand_written_reading(vehicles, data):
    """(i)-(iv) and HV (i)-(ii) equal the paper's inequalities evaluated by hand (paper parameters, a = a^i_min)."""
    x = [F(v[0]) for v in vehicles]
    beta = [v[1] for v in vehicles]
    alpha = [v[1] if v[2] is None else v[2] for v in vehicles]
    state = [v[3] for v in vehicles]
    cls = [v[4] for v in vehicles]
    speed = [F(v[5]) for v in vehicles]
    i = data.draw(st.integers(0, len(vehicles) - 1))
    view = LaneView(x, beta, alpha, state, cls)
    T = F(-speed[i], -8)
    got = {c.id: c for c in lane_change_conditions(PROTOCOL, None, PARAMS, view, speed, i, T=T)}
    s = safety_sets(view, i)
    a = F(-8)
    if s.plus_i1:
        j = min(s.plus_i1, key=lambda c: (x[c] - x[i] + ds(speed[c], a), c))
        assert (x[j] - x[i] >= d0(speed[i], speed[j], a)) == got["iv.i"].holds
    cand = s.plus_i2 | s.plus_h
    if cand:
        assert (min(x[c] for c in cand) - x[i] >= ds(speed[i], a)) == got["iv.ii"].holds
    assert all(x[i] - x[k] >= ds(speed[k], a) for k in s.minus_i) == got["iv.iii"].holds
    assert all(x[i] - x[k] >= 42 * T + ds(F(42), a) for k in s.minus_h) == got["iv.iv"].holds
    tgt = alpha[i] if alpha[i] != beta[i] else (0 if beta[i] != 0 else 1)
    hv = {c.id: c for c in hv_conditions(PROTOCOL, None, PARAMS, x, speed, beta, tgt, i)}
    ahead = [c for c in range(len(x)) if c != i and beta[c] == tgt and x[c] >= x[i]]
    behind = [c for c in range(len(x)) if c != i and beta[c] == tgt and x[c] <= x[i]]
    if ahead:
        assert (min(x[c] for c in ahead) - x[i] > ds(speed[i], F(-6))) == hv["hv.i"].holds
    if behind:
        k = max(behind, key=lambda c: (x[c], -c))
        assert (x[i] - x[k] > ds(speed[k], F(-6))) == hv["hv.ii"].holds


def test_trace_roundtrip_multilane(tmp_path):
    """A multi-lane trace (y, theta, lane, fsm, lane-change records) saves and loads back."""
    from provesafe.sim.traceio import load_trace, save_trace

    sc = world(("iv", F(40), F(10), 0, 1, 0), ("iv", F(0), F(10), 1), steps=40)
    trace = run(sc, PROTOCOL, PARAMS)
    back = load_trace(save_trace(trace, tmp_path / "m.npz"))
    assert np.array_equal(trace.y, back.y)
    assert list(trace.fsm.reshape(-1)) == list(back.fsm.reshape(-1))
    assert trace.meta["lane_changes"][0]["start_step"] == back.meta["lane_changes"][0]["start_step"]


def test_exact_trace_roundtrip_keeps_enclosures(tmp_path):
    """An exact multi-lane trace saves its balls as exact bounds and loads back balls containing them."""
    from provesafe.sim.traceio import load_trace, save_trace

    sc = world(("iv", F(40), F(10), 0, 1, 0), ("iv", F(0), F(10), 1), steps=20)
    trace = run(sc, PROTOCOL, PARAMS, exact=True)
    back = load_trace(save_trace(trace, tmp_path / "e.npz"))
    x, y = trace.x[-1, 0], back.x[-1, 0]
    assert isinstance(x, Ball) and isinstance(y, Ball)
    assert y.lower <= x.lower and x.upper <= y.upper
    assert trace.x[-1, 1] == back.x[-1, 1]  # the straight-driving vehicle stays an exact Fraction


def test_a_completed_lane_change_is_processing_during_its_last_slot():
    """Regression (found by the multi-lane hunt as a 'lane-change' violation): an IV whose lane change ends at
    t was processing during [t-h, t), so at t another IV's conditions see it as s(t-h) = processing (a c^l
    candidate), not as a free c^j; the FSM and the independent audit then agree."""
    from provesafe.hunt.codec import Source, scenario_from_json

    doc = {"name": "lc-handover", "steps": 212, "vehicles": [
        {"cls": "iv", "x": "1900609/30000", "v": "30", "lane": 1, "target_lane": 0, "request_at": 0},
        {"cls": "hv", "x": "1900309/30000", "v": "679/50", "lane": 1},
        {"cls": "hv", "x": "1006009/30000", "v": "0", "lane": 0, "target_lane": 1, "request_at": 10},
        {"cls": "iv", "x": "0", "v": "20", "lane": 0},
        {"cls": "iv", "x": "2166709/30000", "v": "157/4", "lane": -1, "target_lane": 0, "request_at": 0},
        {"cls": "hv", "x": "1654279/30000", "v": "1/25", "lane": -1}],
        "leader": {"-1": [{"accel": "-6", "slots": 131}],
                   "0": [{"accel": "-6", "slots": 10}, {"accel": "4", "slots": 20}, {"accel": "-6", "slots": 5}]},
        "hv_actions": {"1": [{"accel": "4", "slots": 212}]}, "iv_choice": "optimal", "objective": "follow"}
    sc = scenario_from_json(doc, "scenario", Source("test"))
    trace = run(sc, PROTOCOL, PARAMS)
    ends = {r["vehicle"]: r["end_step"] for r in trace.meta["lane_changes"]}
    assert 211 == ends[4]
    assert ("processing", "free") == (trace.fsm[210][4], trace.fsm[211][4])
    assert "processing" != trace.fsm[211][0]  # vehicle 0 may not start while vehicle 4 is still processing
    assert all(c["holds"] for c in trace.meta["audit"])
    assert not [v for v in trace.violations if v.property == "lane-change"]

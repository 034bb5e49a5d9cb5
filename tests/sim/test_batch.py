"""The batch screening path agrees with the reference engine (float mode) on random single-lane scenarios."""

from __future__ import annotations

import random
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from provesafe import Interpretation, get_protocol, load_params
from provesafe.hunt.strategies import RandomChooser, ScenarioSpace
from provesafe.mpc import largest_true
from provesafe.mpc.batched import largest_feasible
from provesafe.sim import run
from provesafe.sim.api import Scenario, Segment, VehicleSpec
from provesafe.sim.batch import run_batch, supports, unsupported_reason

PAPER = load_params("paper")
FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "variants"


def fixture(name: str) -> str:
    """The path of a test-fixture variant (deliberately broken or conservative; not shipped)."""
    return str(FIXTURES / f"{name}.toml")


LMK = get_protocol("lmk")
TOL = 1e-9


def _reference_violations(trace) -> list[tuple[str, int, int, float]]:  # type: ignore[no-untyped-def]
    return [(w.property, int(w.step), int(w.vehicle), float(w.margin)) for w in trace.violations]


def assert_agrees(scenarios: list[Scenario], protocol=LMK, interp=None) -> None:  # type: ignore[no-untyped-def]
    """Same violations (property, step, vehicle, in order) and margins within 1e-9 as provesafe.sim.run."""
    outs = run_batch(scenarios, protocol, PAPER, interp, record=True).outcomes
    for sc, out in zip(scenarios, outs, strict=True):
        ref = run(sc, protocol, PAPER, interp)
        if not np.isfinite(np.asarray(ref.x, dtype=float)).all():
            # the reference engine's max-feasible u* is NaN when MPC (5) is feasible only within FLOAT_TOL
            # (its IV then drives on NaN); the batch path brakes there instead: nothing to compare
            continue
        expected = _reference_violations(ref)
        actual = [(w.property, w.step, w.vehicle, w.margin) for w in out.violations or []]
        assert [e[:3] for e in expected] == [a[:3] for a in actual], sc
        for e, a in zip(expected, actual, strict=True):
            assert abs(e[3] - a[3]) <= TOL, (e, a)
        summary = ref.meta["min_margin"]
        assert sorted(summary) == sorted(out.min_margin), sc
        for prop, rec in summary.items():
            assert abs(rec["margin"] - out.min_margin[prop].margin) <= TOL, (prop, rec, out.min_margin[prop])
        firsts = {}
        for w in ref.violations:
            firsts.setdefault(w.property, (int(w.step), int(w.vehicle)))
        assert firsts == {p: (w.step, w.vehicle) for p, w in out.first.items()}


@st.composite
def single_lane(draw) -> Scenario:  # type: ignore[no-untyped-def]
    n = draw(st.integers(2, 4))
    classes = [draw(st.sampled_from(["iv", "hv"])) for _ in range(n)]
    speeds = [Fraction(draw(st.integers(0, 350)), 10) for _ in range(n)]
    gaps = [Fraction(draw(st.integers(50, 6000)), 100) for _ in range(n - 1)]
    xs = [sum(gaps, Fraction(0))]
    for g in gaps:
        xs.append(xs[-1] - g)
    platoon = draw(st.booleans())
    ids = [("p" if platoon and c == "iv" and i > 0 else None) for i, c in enumerate(classes)]
    vehicles = tuple(VehicleSpec(c, xs[i], speeds[i], platoon=ids[i]) for i, c in enumerate(classes))
    seg = st.builds(Segment, st.integers(-16, 8).map(lambda k: Fraction(k, 2)), st.integers(1, 60))
    leader = tuple(draw(st.lists(seg, max_size=3)))
    hv_actions = {i: tuple(draw(st.lists(seg, min_size=1, max_size=2))) for i in range(1, n)
                  if classes[i] == "hv" and draw(st.booleans())}
    choice = draw(st.sampled_from(["brake", "min-feasible", "max-feasible"]))
    desired = draw(st.one_of(st.none(), st.integers(0, 40).map(Fraction)))
    return Scenario("random", vehicles, draw(st.integers(0, 80)), {0: leader} if leader else {}, hv_actions, choice,
                    desired_speed=desired)


@settings(max_examples=8, deadline=None)
@given(st.lists(single_lane(), min_size=1, max_size=3))
def test_batch_agrees_with_reference(scenarios: list[Scenario]) -> None:
    """Random single-lane chains run as one batch give the reference engine's violations and margins."""
    assert_agrees(scenarios)


@pytest.mark.slow
def test_batch_agrees_on_the_hunter_space() -> None:
    """Scenarios of the hunter's space (gaps at the hypothesis boundary) agree, on lmk and a broken variant."""
    for name in ("lmk", "hunt-broken-weak-brake"):
        proto = get_protocol(name if name == "lmk" else fixture(name))
        space = ScenarioSpace(proto, (PAPER,), Interpretation(), max_steps=60)
        chooser = RandomChooser(random.Random(11))
        cases = [space.draw(chooser).scenario for _ in range(40)]
        batchable = [sc for sc in cases if supports(sc)]
        assert len(batchable) >= 20
        assert_agrees(batchable, proto)


def test_batch_agrees_under_other_readings() -> None:
    """The 'safe' and 'infeasible' readings change collision thresholds and fallbacks identically."""
    interp = Interpretation({"safe": "length", "infeasible": "hold"})
    lead = (Segment(Fraction(-8), 40),)
    scs = [Scenario("tight", (VehicleSpec("iv", Fraction(9), Fraction(15)), VehicleSpec("iv", Fraction(0),
                                                                                       Fraction(20))),
                    60, {0: lead}, {}, choice) for choice in ("brake", "max-feasible")]
    assert_agrees(scs, LMK, interp)
    outs = run_batch(scs, LMK, PAPER, interp).outcomes
    assert all(o.violated("mpc-infeasible") for o in outs)


def test_unsupported_scenarios_are_refused() -> None:
    """The optimal choice and multi-lane scenarios are refused with the reason."""
    sc = Scenario("opt", (VehicleSpec("iv", Fraction(30), Fraction(10)), VehicleSpec("iv", Fraction(0),
                                                                                     Fraction(10))), 5)
    assert "solver" in (unsupported_reason(sc) or "")
    with pytest.raises(ValueError, match="batch path"):
        run_batch([sc], LMK, PAPER)


def test_largest_feasible_matches_grid_search() -> None:
    """The chord search finds the grid search's transition of a monotone margin within 1e-12."""
    rng = np.random.default_rng(3)
    lo = rng.uniform(0, 30, 200)
    hi = lo + rng.uniform(0, 0.2, 200)
    root = lo + rng.uniform(-0.05, 0.25, 200)

    def margin(u: np.ndarray) -> np.ndarray:
        r, a = (root, lo) if u.ndim == 1 else (root[:, None], lo[:, None])
        return np.asarray(-(u - r) * (1 + (u - a) ** 2))

    ours = largest_feasible(margin, lo, hi)
    ref = largest_true(lambda u: margin(u) >= 0, lo, hi)
    assert np.array_equal(np.isnan(ref), np.isnan(ours))
    ok = ~np.isnan(ref)
    assert np.max(np.abs(ref[ok] - ours[ok])) <= 1e-12
    assert np.all(margin(np.where(ok, ours, lo))[ok] >= 0)


def test_closed_form_root_gives_the_grid_search_answer() -> None:
    """With the closed-form u*, the batch search returns the grid search's first move bit for bit."""
    from provesafe.mpc import build_model, largest_first_move
    from provesafe.mpc.batched import IVModelBatch

    for key in ("single.iv.follower-iv", "single.iv.follower-hv"):
        ivm = IVModelBatch.build(build_model(LMK, key, None, PAPER, PAPER.horizon, cls="iv"))
        rng = np.random.default_rng(5)
        v, vL = rng.uniform(0, 42, 400), rng.uniform(0, 42, 400)
        gap = np.asarray(ivm.distance(v, vL), dtype=float) + rng.uniform(-1, 2, 400)
        lt, c0 = ivm.state(vL)
        lo, hi = np.maximum(0.0, v + ivm.lo_step), np.minimum(ivm.v_max, v + ivm.hi_step)
        root = ivm.root(gap, lt, c0)
        assert np.isfinite(root).mean() > 0.9
        ours = largest_feasible(lambda w: ivm.margin(w, gap, lt, c0), lo, hi, root=root,  # noqa: B023
                                margin_rows=lambda w, r: ivm.margin(w, gap[r], lt[r], c0[r]))  # noqa: B023
        ref = largest_first_move(ivm.model, v, vL, gap)
        assert np.array_equal(np.isnan(ref), np.isnan(ours))
        ok = ~np.isnan(ref)
        assert np.array_equal(ref[ok], ours[ok])
        inside = ok & (ref < hi) & np.isfinite(root)
        assert np.max(np.abs(root[inside] - ref[inside])) <= 1e-9

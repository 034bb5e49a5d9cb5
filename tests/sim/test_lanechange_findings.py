"""The multi-lane findings of issue 14, end to end: the counterexamples of the lane-change obligations
(``provesafe.prove.lanechange``) replayed by the multi-lane simulator."""

from __future__ import annotations

from fractions import Fraction as F

from provesafe.catalog import get_protocol
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.prove.engine import build_parts
from provesafe.prove.obligations import SPECS
from provesafe.sim import Scenario, Segment, VehicleSpec, run

LMK = get_protocol("lmk")
PAPER = load_params("paper")


def _replay(oid: str, name: str, point: dict[str, F]):  # type: ignore[no-untyped-def]
    part = next(p for p in build_parts(SPECS[oid], LMK, PAPER, Interpretation()) if p.name.startswith(name))
    return part.replay(point)


def test_hv_light_beside_an_iv_makes_its_mpc_infeasible_at_once() -> None:
    """An HV that switches its light on right beside an IV (both 20 m/s) puts the IV into C^Yield at gap 0: the
    exact multi-lane replay finds its MPC (5) infeasible at step 1 by -100/3 m, the margin the obligation
    lanechange.yield-entry computes for the same state."""
    rr = _replay("lanechange.yield-entry", "entry: an HV switches its light on", {"v": F(20), "vL": F(20), "gap": F(0)})
    sc = Scenario("light-beside", (VehicleSpec("iv", F(0), F(20), 1), VehicleSpec("hv", F(0), F(20), 0, 1, 0)), 2)
    trace = run(sc, LMK, PAPER, exact=True)
    hits = [v for v in trace.violations if v.property == "mpc-infeasible" and v.vehicle == 0]
    assert 1 == hits[0].step
    assert rr.margin == hits[0].margin == F(-100, 3)
    assert "multi.iv.yield" in hits[0].detail


def _hv_behind_iv(steps: int) -> Scenario:
    """lanechange.hv-follows-iv's counterexample as a world: an IV (lane 0) braking with a^i_min from 42 m/s, an HV
    20003/10000 m behind it at 42 m/s (its multi.hv row exactly), a third vehicle far away in lane 1."""
    return Scenario("hv-behind-iv", (VehicleSpec("iv", F(20003, 10000), F(42), 0), VehicleSpec("hv", F(0), F(42), 0),
                                     VehicleSpec("iv", F(-500), F(0), 1)), steps,
                    leader={0: (Segment(F(-8), steps),)})


def test_iv_hv_behind_literal_collision_reproduces_in_the_simulator() -> None:
    """The obligation's chain (both braking to rest) and the float multi-lane run agree: collision at slot 141."""
    rr = _replay("lanechange.hv-follows-iv", "collision", {"v": F(42), "vL": F(42), "gap": F(20003, 10000)})
    assert rr.violated and F(-19, 10000) == rr.margin
    trace = run(_hv_behind_iv(150), LMK, PAPER)
    first = min((v for v in trace.violations if v.property == "collision"), key=lambda v: v.step)
    assert 141 == first.step  # recorded for the vehicle behind once they have met
    assert abs(float(first.margin) - (-0.0019)) < 1e-9


def test_iv_hv_behind_literal_collision_replays_exactly() -> None:
    """The same world in the exact multi-lane replay: collision at slot 141 by exactly 19/10000 m."""
    trace = run(_hv_behind_iv(150), LMK, PAPER, exact=True)
    first = min((v for v in trace.violations if v.property == "collision"), key=lambda v: v.step)
    assert (141, F(-19, 10000)) == (first.step, first.margin)

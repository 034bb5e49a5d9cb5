"""Safety with the `infeasible` fallback (issue #13, item 2): invariants proved, trajectories replayed exactly."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import pytest
import sympy as sp

from provesafe.catalog import get_protocol
from provesafe.claims import fallback as CF
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.prove import replay as R
from provesafe.prove import run_prove
from provesafe.prove import trajectory as T
from provesafe.prove.obligations import ASSUMPTIONS, SPECS
from provesafe.vocabulary import SYM

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "variants"
PAPER = load_params("paper")
LMK = get_protocol("lmk")
F = Fraction
RK = "single.iv.follower-iv"


def _one(protocol: str, oid: str, reading: str):
    proto = get_protocol(protocol if protocol in ("lmk", "lmk-repaired") else str(FIXTURES / f"{protocol}.toml"))
    (res,) = run_prove(proto, PAPER, Interpretation.parse(reading), obligations=[oid]).results
    return res


@pytest.mark.slow
def test_the_braking_fallback_is_safe_on_the_paper_by_the_braking_envelope() -> None:
    """lmk, default reading (brake with a^i_min): the rule invariant fails, the braking envelope is proved."""
    o = _one("lmk", "thm1.fallback-no-collision", "default")
    assert "proved" == o.verdict.value
    assert "(B) the braking envelope" in o.reason
    cands = {c["invariant"]: c["proved"] for c in o.evidence["candidates"]}
    assert {"(A) the rule's initial condition": False, "(B) the braking envelope": True} == cands
    assert () == SPECS["thm1.fallback-no-collision"].assumptions


@pytest.mark.slow
def test_holding_the_speed_collides_on_the_paper_with_an_exact_trajectory() -> None:
    """lmk, infeasible=hold: MPC (5) infeasible while the IV creeps; holding its speed ends in a collision."""
    o = _one("lmk", "thm1.fallback-no-collision", "infeasible=hold")
    assert "refuted" == o.verdict.value
    cx = o.counterexample
    traj = cx["trajectory"]
    assert "collision" == traj["violation"]["property"]
    assert traj["violation"]["margin"].startswith("-")
    # the start satisfies Theorem 1's hypothesis and the run replays exactly (independently of the record)
    v, vL, gap = (F(cx["state"][k]) for k in ("v", "vL", "gap"))
    interp = Interpretation({"infeasible": "hold"})
    assert gap >= R.rule_distance(LMK, interp, PAPER, RK, v, vL) and gap > 0
    run = T.run_pair(LMK, interp, PAPER, RK, "a_i", v, vL, gap, follower=traj["follower_when_feasible"])
    assert run.violation is not None
    assert (traj["violation"]["step"], F(traj["violation"]["margin"])) == (run.violation[1], run.violation[2])


@pytest.mark.slow
def test_min_gap_fails_at_the_start_on_the_raw_reading() -> None:
    """The raw D0_s allows gap < d_min at t = 0 (v = 0, vL = v_max): a zero-slot trajectory refutes min-gap."""
    o = _one("lmk", "thm1.fallback-min-gap", "default")
    assert "refuted" == o.verdict.value
    assert 0 == o.counterexample["trajectory"]["violation"]["step"]


@pytest.mark.slow
def test_the_repaired_variant_never_falls_back_behind_any_leader() -> None:
    """lmk-repaired, Theorem 2 (ii)'s IV: the rule's initial condition keeps MPC (5) feasible (no fallback)."""
    o = _one("lmk-repaired", "thm2.fallback-no-collision", "infeasible=hold")
    assert "proved" == o.verdict.value
    assert "no fallback" in o.reason


@pytest.mark.slow
@pytest.mark.parametrize(("variant", "oid"), [("broken-d0-half-stop", "thm1.fallback-no-collision"),
                                              ("broken-d1-half-stop", "thm2.fallback-no-collision")])
def test_a_broken_distance_is_refuted_with_a_replayed_collision(variant: str, oid: str) -> None:
    """Half the braking distance: no invariant holds and an exact trajectory from the hypothesis collides."""
    o = _one(variant, oid, "default")
    assert "refuted" == o.verdict.value
    assert o.counterexample["replayed"] is True
    assert o.counterexample["trajectory"]["violation"]["margin"].startswith("-")


@pytest.mark.slow
def test_trajectory_agrees_with_the_reference_simulator() -> None:
    """The pair runner and provesafe.sim give the same exact states over the first slots of the hold collision."""
    from provesafe.sim import Scenario, Segment, VehicleSpec, run

    interp = Interpretation({"infeasible": "hold"})
    v, vL = F(79, 1000), F(4, 5)
    gap = R.rule_distance(LMK, interp, PAPER, RK, v, vL)
    n = 4  # MPC (5) is infeasible from the first slot on (the leader brakes as hard as it may)
    mine = T.run_pair(LMK, interp, PAPER, RK, "a_i", v, vL, gap, steps=n)
    assert mine.fast_forward is None and list(range(n + 1)) == mine.step_of
    assert n == mine.infeasible_steps
    sc = Scenario("hold", (VehicleSpec("iv", F(0), v), VehicleSpec("iv", gap, vL)), steps=n,
                  leader={0: (Segment(PAPER.a_i, n),)}, iv_choice="brake")
    trace = run(sc, LMK, PAPER, interp, exact=True)
    for k in range(n + 1):
        assert mine.states[k] == (trace.v[k][0], trace.v[k][1], trace.x[k][1] - trace.x[k][0])


def test_the_fallback_speed_follows_the_reading() -> None:
    """brake: a^i_min; rule-brake: the rule's a (a^h_min for D1_s's row); hold: the previous speed."""
    v = SYM["v"]
    got = {r: CF.fallback_speed(LMK, "single.iv.follower-hv", Interpretation({"infeasible": r}))
           for r in ("brake", "rule-brake", "hold")}
    h = SYM["h"]
    assert got["hold"] == v
    assert got["brake"] == sp.Max(0, v + SYM["a_i"] * h)
    assert got["rule-brake"] == sp.Max(0, v + SYM["a_h"] * h)
    assert CF.fallback_braking(LMK, RK, Interpretation({"infeasible": "hold"})) is None


def test_every_assumption_id_is_explained() -> None:
    """Each obligation's assumptions are ids of ASSUMPTIONS; the fallback claims drop MPC (5)'s feasibility."""
    for spec in SPECS.values():
        assert set(spec.assumptions) <= set(ASSUMPTIONS), spec.id
    assert "mpc5-feasible" in SPECS["thm1.no-collision"].assumptions
    for oid in ("thm1.fallback-no-collision", "thm1.fallback-min-gap", "thm2.fallback-no-collision",
                "thm2.fallback-min-gap"):
        assert not SPECS[oid].assumptions
        assert "infeasible" in SPECS[oid].deps


def test_braking_envelope_bounds_the_discrete_braking_travel() -> None:
    """x^2/(-2a) - x h/2 <= h sum_k max(0, x + k a h) <= x^2/(-2a) at exact speeds (the envelope's derivation)."""
    a, h = PAPER.a_i, PAPER.h
    for x in [F(0), F(1, 25), F(2, 25), F(1, 10), F(7, 3), F(5), F(42)]:
        travel, cur = F(0), x
        while cur > 0:
            cur = max(F(0), cur + a * h)
            travel += cur * h
        assert x ** 2 / (-2 * a) - x * h / 2 <= travel <= x ** 2 / (-2 * a)
    e = CF.braking_envelope(SYM["a_i"], SYM["a_i"]).xreplace(PAPER.subs("iv"))
    assert 0 == e.xreplace({SYM["v"]: 0, SYM["vL"]: 0})


def test_readings_with_the_same_problem_are_decided_once() -> None:
    """For Theorem 1's IV (rule braking a^i_min) `brake` and `rule-brake` are the same move: one fingerprint;
    `hold` and Theorem 2's IV (rule braking a^h_min) differ."""
    from provesafe.prove import special

    def fp(oid: str, reading: str):
        return special.reading_fingerprint(SPECS[oid], LMK, PAPER, Interpretation({"infeasible": reading}))

    assert fp("thm1.fallback-no-collision", "brake") == fp("thm1.fallback-no-collision", "rule-brake")
    assert fp("thm1.fallback-no-collision", "brake") != fp("thm1.fallback-no-collision", "hold")
    assert fp("thm2.fallback-no-collision", "brake") != fp("thm2.fallback-no-collision", "rule-brake")
    assert "lead.accel" not in special.effective_deps(SPECS["thm1.fallback-no-collision"], LMK, PAPER)

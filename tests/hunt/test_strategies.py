"""The scenario space: initial conditions at or inside the theorem's hypothesis, from the protocol."""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings

from provesafe import Interpretation, get_protocol, load_params
from provesafe.claims import initial_distance
from provesafe.compile import exact_function
from provesafe.hunt.strategies import Case, RandomChooser, ScenarioSpace, scenarios

PAPER = load_params("paper")
SPACE = ScenarioSpace(get_protocol("lmk"), (PAPER,), Interpretation())


@settings(max_examples=60, deadline=None)
@given(scenarios(SPACE))
def test_gaps_satisfy_the_hypothesis(case: Case) -> None:
    """Every gap is at least the rule distance (claims.initial_distance), and positive."""
    vs = case.scenario.vehicles
    classes = [v.cls for v in vs]
    platoons = [v.platoon for v in vs]
    for i in range(1, len(vs)):
        key = SPACE.rule_key(classes, i, platoons)
        expr = initial_distance(SPACE.protocol, key, SPACE.interp).xreplace(PAPER.subs(classes[i]))
        vF = vs[i + 1].v if i + 1 < len(vs) else 0
        d = exact_function(expr, ["v", "vL", "vF"])(vs[i].v, vs[i - 1].v, vF)
        gap = vs[i - 1].x - vs[i].x
        assert gap >= d
        assert gap > 0


@settings(max_examples=60, deadline=None)
@given(scenarios(SPACE))
def test_front_vehicle_brakes_within_its_rule(case: Case) -> None:
    """A front IV followed by an HV is never commanded harder braking than a^h_min (Theorem 2 (ii))."""
    vs = case.scenario.vehicles
    limit = SPACE.front_brake_limit(PAPER, [v.cls for v in vs], [v.platoon for v in vs])
    for seg in case.scenario.leader.get(0, ()):
        assert seg.accel >= limit


def test_random_chooser_is_seeded() -> None:
    """The same seed draws the same scenarios."""
    a = [SPACE.draw(RandomChooser(random.Random(7))).scenario for _ in range(3)]
    b = [SPACE.draw(RandomChooser(random.Random(7))).scenario for _ in range(3)]
    assert a == b


def test_random_baseline_draws_the_whole_space() -> None:
    """Uniform random search draws speeds and slacks across their ranges, not only the hunter's specials."""
    from fractions import Fraction

    from provesafe.hunt.strategies import SLACK_MAX

    rng = RandomChooser(random.Random(3))
    cases = [SPACE.draw(rng) for _ in range(150)]
    speeds = {v.v for c in cases for v in c.scenario.vehicles}
    assert len(speeds) > 100
    assert not speeds <= set(SPACE.speeds(PAPER))
    slacks = []
    for c in cases:
        vs = c.scenario.vehicles
        classes, platoons = [v.cls for v in vs], [v.platoon for v in vs]
        for i in range(1, len(vs)):
            d = SPACE.hypothesis_gap(PAPER, SPACE.rule_key(classes, i, platoons), classes[i], vs[i].v, vs[i - 1].v,
                                     vs[i + 1].v if i + 1 < len(vs) else Fraction(0))
            slacks.append(vs[i - 1].x - vs[i].x - max(d, SPACE.collision_threshold(PAPER) + Fraction(1, 100)))
    assert min(slacks) >= 0 and max(slacks) <= SLACK_MAX
    assert max(slacks) > SLACK_MAX / 2
    assert {c.scenario.iv_choice for c in cases} == set(SPACE.iv_choices)


def test_corner_examples_satisfy_the_hypotheses() -> None:
    """Every corner example starts at the hypothesis distance and brakes within the protocol's limits."""
    from provesafe.hunt.corners import corner_cases

    corners = corner_cases(SPACE)
    assert len(corners) >= 40
    for case in corners:
        vs = case.scenario.vehicles
        classes, platoons = [v.cls for v in vs], [v.platoon for v in vs]
        for i in range(1, len(vs)):
            assert vs[i - 1].x - vs[i].x >= SPACE.hypothesis_gap(
                PAPER, SPACE.rule_key(classes, i, platoons), classes[i], vs[i].v, vs[i - 1].v,
                vs[i + 1].v if i + 1 < len(vs) else 0)
        limit = SPACE.front_brake_limit(PAPER, classes, platoons)
        assert all(seg.accel >= limit for seg in case.scenario.leader.get(0, ()))
    assert corners[0].scenario.iv_choice == "brake"


def _hunter_draws(n: int, draw: object) -> list:
    """*n* values drawn by *draw(data)* inside a seeded Hypothesis run (local-constants pool emptied, as in a hunt)."""
    from hypothesis import HealthCheck, Phase
    from hypothesis import seed as hseed
    from hypothesis import strategies as st

    from provesafe.hunt.generate import _no_local_constants

    out: list = []

    @hseed(0)
    @settings(max_examples=n, database=None, phases=[Phase.generate], deadline=None, derandomize=False,
              suppress_health_check=list(HealthCheck))
    @given(st.data())
    def run(data: object) -> None:
        out.append(draw(data))  # type: ignore[operator]

    with _no_local_constants():
        run()
    return out


def test_uniform_index_spreads_over_the_whole_range() -> None:
    """uniform_index(4201) puts between 15 % and 35 % of its draws in each quarter of the range (Hypothesis'
    own st.integers(0, 4200) puts about half of them below 256)."""
    from provesafe.hunt.strategies import uniform_index

    xs = _hunter_draws(200, lambda data: data.draw(uniform_index(4201)))
    assert all(0 <= x <= 4200 for x in xs)
    shares = [sum(1 for x in xs if q * 1050 <= x < (q + 1) * 1050 + (q == 3)) / len(xs) for q in range(4)]
    assert all(0.15 <= s <= 0.35 for s in shares), shares


@pytest.mark.slow
def test_hunter_draws_interior_speeds() -> None:
    """At least a third as many of the hunter's leader speeds as of uniform draws (18/42) lie in the interior
    (21, 29) u (31, 41) m/s, which holds no special value: the boundary preference does not starve the
    interior (measured 18 %; 4 % before the uniform half of ``HypothesisChooser.number``)."""
    from provesafe.hunt.strategies import HypothesisChooser

    vs = _hunter_draws(500, lambda data: SPACE.draw(HypothesisChooser(data)).scenario.vehicles[0].v)
    share = sum(1 for v in vs if 21 < v < 29 or 31 < v < 41) / len(vs)
    assert share >= 18 / 42 / 3, share

"""The scenario space: initial conditions at or inside the theorem's hypothesis, from the protocol."""

from __future__ import annotations

import random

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
    corners = SPACE.corner_cases()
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

"""Genomes and the margin climb's moves: replaying a genome draws the same case, and every neighbour the
climb draws lies in the scenario space (gaps at or above the rule distance, braking within the front
vehicle's limit)."""

from __future__ import annotations

import random
from fractions import Fraction

from hypothesis import given, settings
from hypothesis import strategies as st

from provesafe import Interpretation, get_protocol, load_params
from provesafe.hunt.choosers import Chooser, RandomChooser
from provesafe.hunt.climb import crossover, mutate, mutate_value
from provesafe.hunt.genome import FreshChooser, Gene, GeneChooser, RecordingChooser, snap, values_of
from provesafe.hunt.space import ScenarioSpace
from provesafe.hunt.terms import KINDS, Case

PAPER = load_params("paper")
SPACE = ScenarioSpace(get_protocol("lmk"), (PAPER,), Interpretation(), KINDS, max_steps=120)


class _NoFallback(Chooser):
    """Fails on any question: a replayed genome must answer all of them."""

    def choice(self, options, label):  # type: ignore[no-untyped-def]
        raise AssertionError(f"unanswered question {label!r}")

    integer = number = bias = choice  # type: ignore[assignment]


def _draw(seed: int) -> tuple[tuple[Gene, ...], Case]:
    rec = RecordingChooser(RandomChooser(random.Random(seed)))
    case = SPACE.draw(rec)
    return tuple(rec.genes), case


def _in_space(case: Case) -> None:
    vs = case.scenario.vehicles
    if len({v.lane for v in vs}) > 1:
        return
    classes, platoons = [v.cls for v in vs], [v.platoon for v in vs]
    for i in range(1, len(vs)):
        d = SPACE.hypothesis_gap(PAPER, SPACE.rule_key(classes, i, platoons), classes[i], vs[i].v, vs[i - 1].v,
                                 vs[i + 1].v if i + 1 < len(vs) else Fraction(0))
        assert vs[i - 1].x - vs[i].x >= d
    limit = SPACE.front_brake_limit(PAPER, classes, platoons)
    assert all(seg.accel >= limit for seg in case.scenario.leader.get(0, ()))
    assert all(0 <= v.v <= PAPER.iv.v_max for v in vs)
    assert 1 <= case.scenario.steps <= SPACE.max_steps


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10**6))
def test_replaying_a_genome_draws_the_same_case(seed: int) -> None:
    """Every question of a draw is answered from the recorded genome, and the case is the same."""
    genes, case = _draw(seed)
    again = GeneChooser(values_of(genes), _NoFallback())
    assert SPACE.draw(again) == case
    assert tuple(again.genes) == genes
    assert len({g.key for g in genes}) == len(genes)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10**6), st.integers(0, 10**6), st.integers(0, 10**6))
def test_neighbours_stay_in_the_space(seed_a: int, seed_b: int, seed_m: int) -> None:
    """Mutants and crossovers are drawn inside the space: hypothesis gaps, braking limits, bounds."""
    from provesafe.hunt.climb import Individual

    rng = random.Random(seed_m)
    ga, ca = _draw(seed_a)
    gb, cb = _draw(seed_b)
    for values in (mutate(values_of(ga), ga, rng)[0],
                   crossover(Individual(ga, ca, None, 0.0), Individual(gb, cb, None, 0.0), rng)):  # type: ignore[arg-type]
        case = SPACE.draw(GeneChooser(values, FreshChooser(random.Random(seed_m))))
        _in_space(case)


def test_number_moves_stay_on_the_grid() -> None:
    """A mutated number is snapped back into its domain: on the grid or a special value, inside [lo, hi]."""
    rng = random.Random(1)
    g = Gene("v[0]#0", "number", (Fraction(0), Fraction(42), 100, (Fraction(1, 3),)), Fraction(21))
    for _ in range(300):
        v = snap(Fraction(mutate_value(g, rng)), Fraction(0), Fraction(42), 100, (Fraction(1, 3),))
        assert 0 <= v <= 42
        assert v == Fraction(1, 3) or (v * 100).denominator == 1


def test_genome_keys_count_repeated_labels() -> None:
    """Questions asked twice with one label (front vehicles of several lanes) get distinct keys."""
    space = ScenarioSpace(get_protocol("lmk"), (PAPER,), Interpretation(), ("ml-fig5",), max_steps=120)
    rec = RecordingChooser(RandomChooser(random.Random(4)))
    space.draw(rec)
    keys = [g.key for g in rec.genes]
    assert len(keys) == len(set(keys))
    assert any(k.endswith("#1") for k in keys)

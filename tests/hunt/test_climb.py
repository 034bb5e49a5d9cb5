"""The margin climb on a synthetic margin: it assembles a rare conjunction from partial progress, where
uniform draws need hundreds of tries, and it is deterministic. The simulator is replaced by a margin that
is a function of the drawn case (the search sees only margins, as with the real monitors)."""

from __future__ import annotations

import random
from fractions import Fraction
from typing import Any

import pytest

from provesafe import Interpretation, get_protocol, load_params
from provesafe.hunt import climb as climb_module
from provesafe.hunt.choosers import RandomChooser
from provesafe.hunt.climb import Individual, climb, elite, margin_of
from provesafe.hunt.evaluation import Evaluation
from provesafe.hunt.genome import RecordingChooser
from provesafe.hunt.outcome import PropertyHunt
from provesafe.hunt.space import ScenarioSpace
from provesafe.hunt.terms import Case

PAPER = load_params("paper")
PROTO = get_protocol("lmk")
SPACE = ScenarioSpace(PROTO, (PAPER,), Interpretation(), ("pair", "iv-hv"), max_steps=200,
                      iv_choices=("brake", "max-feasible", "min-feasible"))
BAND = Fraction(67, 2)  # 33.5 m/s: not one of the space's special speeds


def synthetic(case: Case, *args: Any, **kwargs: Any) -> Evaluation:
    """A 'collision' margin [m] that falls as the leader's speed nears 33.5 m/s, with an IV choosing the
    largest feasible move and a leader that holds its speed; violated inside a 1/4 m/s band with both.
    Kind iv-hv has a trap instead: margins down to 0.3 m (closer than most), never violated."""
    sc = case.scenario
    lead = sc.vehicles[0].v + sum(s.accel * min(s.slots, 50) for s in sc.leader.get(0, ())) * Fraction(1, 100)
    m = float(abs(lead - BAND)) - 0.25
    if sc.iv_choice != "max-feasible":
        m += 3.0
    if case.kind == "iv-hv":  # a near miss that never breaks: a local minimum the search must leave
        m = 0.3 + float(abs(sc.vehicles[0].v - 20)) / 100
    violated = frozenset({"collision"}) if m <= 0 else frozenset()
    return Evaluation(case, "synthetic", {"collision": m}, {}, violated, None, {}, {"collision": m})


def _seeds(n: int, seed: int) -> list[Individual]:
    rng = RandomChooser(random.Random(seed))
    out = []
    for _ in range(n):
        rec = RecordingChooser(rng)
        case = SPACE.draw(rec)
        ev = synthetic(case)
        out.append(Individual(tuple(rec.genes), case, ev, margin_of(ev, "collision")))
    return out


def _climb(seed: int, budget: int) -> int | None:
    out = PropertyHunt("collision")
    res = climb(SPACE, "collision", PROTO, Interpretation(), out, _seeds(16, seed), budget, seed)
    return out.simulations if res.hit is not None else None


def _random(seed: int, budget: int) -> int | None:
    rng = RandomChooser(random.Random(1000 + seed))
    for n in range(1, budget + 1):
        if synthetic(SPACE.draw(rng)).violates("collision"):
            return n
    return None


def test_climb_assembles_the_narrow_band_within_its_budget(monkeypatch: pytest.MonkeyPatch) -> None:
    """From 16 uniform seeds the climb reaches the 1/4 m/s band (with the IV choice it needs) within 300
    screenings for each of three fixed seeds, and the case it returns is a violating one: its margin is
    <= 0, its IV choice is max-feasible, its kind is not the trap. (How much sooner than uniform draws is a
    measurement: benchmarks/hunt.py.)"""
    monkeypatch.setattr(climb_module, "evaluate", synthetic)
    for seed in range(3):
        out = PropertyHunt("collision")
        res = climb(SPACE, "collision", PROTO, Interpretation(), out, _seeds(16, seed), 300, seed)
        assert res.hit is not None, (seed, out.simulations)
        assert out.simulations <= 300
        hit = res.hit
        assert hit.margin <= 0 and hit.ev.violates("collision")
        assert hit.case.scenario.iv_choice == "max-feasible" and hit.case.kind != "iv-hv"
        assert synthetic(hit.case).violates("collision")  # the returned case itself, re-screened


def test_uniform_draws_of_the_band_are_rare() -> None:
    """The synthetic bug is rare for uniform draws (the premise of the test above): none of the first 50
    draws of seed 0 hits it."""
    assert _random(0, 50) is None


def test_climb_is_deterministic(monkeypatch: pytest.MonkeyPatch) -> None:
    """The same seed and budget give the same simulations, the same hit and the same case."""
    monkeypatch.setattr(climb_module, "evaluate", synthetic)

    def once() -> tuple[int, str]:
        out = PropertyHunt("collision")
        res = climb(SPACE, "collision", PROTO, Interpretation(), out, _seeds(16, 3), 200, 3)
        return out.simulations, repr(None if res.hit is None else res.hit.case.scenario)

    assert once() == once()


def test_elite_keeps_niches_apart() -> None:
    """No (kind, IV choice) holds more than NICHE_SHARE elites; the best individual is always kept."""
    pop = _seeds(60, 5)
    best = min(pop, key=lambda i: i.margin)
    chosen = elite(pop)
    assert best in chosen
    per: dict[tuple[str, str], int] = {}
    for ind in chosen:
        per[ind.niche] = per.get(ind.niche, 0) + 1
    assert max(per.values()) <= climb_module.NICHE_SHARE
    assert len(chosen) == min(climb_module.ELITE, sum(min(n, climb_module.NICHE_SHARE) for n in
                                                      _niche_sizes(pop).values()))


def _niche_sizes(pop: list[Individual]) -> dict[tuple[str, str], int]:
    out: dict[tuple[str, str], int] = {}
    for ind in pop:
        out[ind.niche] = out.get(ind.niche, 0) + 1
    return out

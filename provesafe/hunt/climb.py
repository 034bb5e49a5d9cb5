"""Margin climbing: an evolutionary search over scenario genomes, steered by the monitors' margins.

Uniform random search (and Hypothesis' generation) draws every scenario afresh, so a bug that needs
several dimensions to line up at once -- a speed inside a narrow band, held for long enough, then a
hard brake -- is found about once in the product of their probabilities. The monitors say more than
"violated or not": every screening run gives each property a signed margin [m] (``score``), and a
scenario that lines up part of the conditions usually comes closer. ``climb`` keeps the scenarios
that came closest and draws their neighbours, so the conditions are assembled one at a time.

The search ((mu + lambda) with niches):

* the population starts from the scenarios already screened (the corner examples and Hypothesis'
  examples), each with its genome (``genome.Gene``: every answer ``ScenarioSpace.draw`` got);
* the elite are the ``ELITE`` individuals with the smallest margin of the hunted property, at most
  ``NICHE_SHARE`` of them with the same (kind, IV choice), so that one family of scenarios does not
  take over the population while another family's margin is still falling;
* every generation draws ``BROOD`` children: a mutant of an elite (rank-weighted: the better, the more
  often), a crossover of two elites then mutated, or, with probability ``FRESH``, a fresh draw of the
  whole space (so the search never samples the space less densely than a fraction of random search);
* a mutation changes 1 + Geometric(1/2) genes: a number moves by a step of 2^-u of its range, u uniform
  in [1, 12] (from half the range down to a few grid points), or is drawn again uniformly or from its
  special values; a choice is drawn again among its options; every answer stays inside the domain
  the draw asks with (``genome.GeneChooser``), so every child lies in the scenario space;
* the genes to change are picked with weight 1 + credit, a gene's credit counting the children that
  came closer than their parent after a change of that gene (most of a scenario's 15-30 answers do not
  matter for a given bug; the search learns which do);
* the children are screened in draw order (``evaluation.evaluate``) up to the first violation.

Only the hunted property's margin and the space's own questions are used: nothing here knows which
protocol or variant is hunted. Deterministic for a seed and a budget. A violation found here is
confirmed by the exact replay like any other (``hunter._confirm``).
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from ..errors import ProvesafeError
from ..interpretations import Interpretation
from ..protocol import Protocol
from .evaluation import Evaluation, evaluate
from .genome import FreshChooser, Gene, GeneChooser, values_of
from .outcome import PropertyHunt, count_simulation
from .space import ScenarioSpace
from .terms import Case

ELITE = 8
"""How many of the closest scenarios are kept as parents."""
NICHE_SHARE = 3
"""At most this many elites share one (kind, IV choice)."""
BROOD = 8
"""Children drawn and screened together per generation."""
FRESH = 0.15
"""The share of children drawn afresh from the whole space."""
CROSSOVER = 0.2
"""The share of children that mix two elites' genes (then mutate)."""
CREDIT = 1.0
"""Weight added to a gene per child that came closer than its parent after a change of that gene."""
NICHE_SIZE = 4
"""Scenarios kept per niche (kind, IV choice)."""
RATE_WEIGHT = 0.1
"""The weight of the newest child in a niche's moving average of how fast its margin falls."""
OPTIMISM = 1.0
"""A niche tried n times is credited with a fall of OPTIMISM * margin / (n + 1) per child on top."""


@dataclass
class Individual:
    """A screened scenario, its genome and its margin [m] for the hunted property (smaller is closer)."""

    genes: tuple[Gene, ...]
    case: Case
    ev: Evaluation
    margin: float

    @property
    def niche(self) -> tuple[str, str]:
        return self.case.kind, self.case.scenario.iv_choice


def margin_of(ev: Evaluation, prop: str) -> float:
    """The hunted property's climbing margin [m] (``score.climb_margins``), +inf where it says nothing."""
    m = ev.climb.get(prop, ev.scores.get(prop, math.inf))
    return m if math.isfinite(m) else math.inf


def mutate_value(g: Gene, rng: random.Random) -> Any:
    """A new answer for gene *g* inside its domain (it may equal the old one for one-option domains)."""
    if g.kind in ("choice", "bias"):
        options = [o for o in g.domain if o != g.value] or list(g.domain)
        return options[rng.randrange(len(options))]
    if g.kind == "integer":
        lo, hi = g.domain
        if rng.random() < 0.5:
            return max(lo, min(hi, g.value + rng.choice((-1, 1))))
        return rng.randint(lo, hi)
    lo, hi, den, specials = g.domain
    r = rng.random()
    if r < 0.6:  # a local step, from half the range down to a few grid points
        span = hi - lo
        step = Fraction(span) * Fraction(2) ** -rng.randint(1, 12)
        step = max(step, Fraction(1, den))
        delta = step * Fraction(rng.randint(1, 8), 4) * rng.choice((-1, 1))
        return Fraction(g.value) + delta
    if r < 0.8 and specials:
        return specials[rng.randrange(len(specials))]
    return Fraction(rng.randint(math.ceil(lo * den), math.floor(hi * den)), den) if hi >= lo else lo


def mutate(values: dict[str, Any], genes: Sequence[Gene], rng: random.Random,
           credit: dict[str, float] | None = None) -> tuple[dict[str, Any], tuple[str, ...]]:
    """*values* with 1 + Geometric(1/2) of *genes* given new answers, and the keys changed. A gene is
    picked with weight 1 + its *credit* (how often changing it brought a child closer than its parent)."""
    out = dict(values)
    n = 1
    while n < len(genes) and rng.random() < 0.5:
        n += 1
    pool = list(genes)
    changed: list[str] = []
    for _ in range(min(n, len(pool))):
        weights = [1.0 + CREDIT * (credit or {}).get(g.key, 0.0) for g in pool]
        g = pool.pop(rng.choices(range(len(pool)), weights)[0])
        out[g.key] = mutate_value(g, rng)
        changed.append(g.key)
    return out, tuple(changed)


def crossover(a: Individual, b: Individual, rng: random.Random) -> dict[str, Any]:
    """Uniform crossover: every key from one of the two parents, half and half."""
    va, vb = values_of(a.genes), values_of(b.genes)
    out: dict[str, Any] = {}
    for key in list(va) + [k for k in vb if k not in va]:
        src = va if (key in va and (key not in vb or rng.random() < 0.5)) else vb
        out[key] = src[key]
    return out


def elite(population: Sequence[Individual]) -> list[Individual]:
    """The ``ELITE`` smallest margins, at most ``NICHE_SHARE`` per niche (ties: the earlier one)."""
    out: list[Individual] = []
    per: dict[tuple[str, str], int] = {}
    for ind in sorted(population, key=lambda i: i.margin):
        if per.get(ind.niche, 0) >= NICHE_SHARE:
            continue
        per[ind.niche] = per.get(ind.niche, 0) + 1
        out.append(ind)
        if len(out) == ELITE:
            break
    return out


def _rank_pick(parents: Sequence[Individual], rng: random.Random) -> Individual:
    """One of *parents* (sorted, closest first), with weight 1 / (rank + 1)."""
    weights = [1.0 / (k + 1) for k in range(len(parents))]
    return rng.choices(list(parents), weights)[0]


class Niches:
    """The population by niche (kind, IV choice), each niche keeping its ``NICHE_SIZE`` closest scenarios.

    A parent is drawn niche first, then by rank inside the niche. The niche is the one expected to reach
    a violation in the fewest children: its best margin divided by how fast that margin falls (a moving
    average of the fall per child drawn from the niche), made optimistic for niches tried only a few
    times. A niche whose margin keeps falling gets most of the children; one that has stalled (a local
    minimum, e.g. a near miss the protocol survives) gets fewer and fewer, however small its margin; a
    niche never tried is tried first. Deterministic."""

    def __init__(self, seeds: Sequence[Individual]) -> None:
        self.members: dict[tuple[str, str], list[Individual]] = {}
        self.pulls: dict[tuple[str, str], int] = {}
        self.rate: dict[tuple[str, str], float] = {}
        for ind in seeds:
            self.add(ind)

    def best(self, niche: tuple[str, str]) -> float:
        m = self.members.get(niche)
        return m[0].margin if m else math.inf

    def add(self, ind: Individual) -> None:
        m = self.members.setdefault(ind.niche, [])
        m.append(ind)
        m.sort(key=lambda i: i.margin)
        del m[NICHE_SIZE:]

    def reward(self, niche: tuple[str, str], before: float) -> None:
        """One child drawn from *niche*, whose best margin was *before* the child was added."""
        after = self.best(niche)
        fall = before - after if math.isfinite(before) and math.isfinite(after) else 0.0
        self.pulls[niche] = self.pulls.get(niche, 0) + 1
        self.rate[niche] = (1 - RATE_WEIGHT) * self.rate.get(niche, 0.0) + RATE_WEIGHT * max(0.0, fall)

    def expected_children(self, niche: tuple[str, str]) -> float:
        """Children this niche is expected to need to reach a margin of 0 (optimistic while little tried)."""
        best = self.best(niche)
        n = self.pulls.get(niche, 0)
        return best / (self.rate.get(niche, 0.0) + OPTIMISM * best / (n + 1))

    def choose(self) -> tuple[str, str] | None:
        """The niche to draw the next parent from (None: no niche with a finite, positive margin)."""
        live = [k for k, m in self.members.items() if m and 0 < m[0].margin < math.inf]
        return min(live, key=self.expected_children) if live else None

    def pick(self, rng: random.Random) -> Individual | None:
        niche = self.choose()
        return None if niche is None else _rank_pick(self.members[niche], rng)

    def all(self) -> list[Individual]:
        return sorted((i for m in self.members.values() for i in m), key=lambda i: i.margin)


@dataclass
class ClimbResult:
    """The first violating case found (None: none within the budget) and its screening."""

    hit: Individual | None
    generations: int


@dataclass(frozen=True)
class _Move:
    """How a child is made from *parent*: the keys changed, and for a one-number step its key and step."""

    parent: Individual | None
    changed: tuple[str, ...] = ()
    step: tuple[str, Fraction] | None = None
    follow_up: bool = False


def _numeric_step(parent: Individual, changed: tuple[str, ...], values: dict[str, Any]) -> tuple[str, Fraction] | None:
    """(key, new - old) when the only change is to one number gene."""
    if len(changed) != 1:
        return None
    g = next((g for g in parent.genes if g.key == changed[0]), None)
    if g is None or g.kind != "number":
        return None
    delta = Fraction(values[g.key]) - Fraction(g.value)
    return (g.key, delta) if delta else None


def climb(space: ScenarioSpace, prop: str, protocol: Protocol, interp: Interpretation, out: PropertyHunt,
          seeds: Sequence[Individual], budget: int, seed: int, *, batch: bool = True,
          stop: Callable[[], bool] | None = None) -> ClimbResult:
    """Climb the margin of *prop* from *seeds* for at most *budget* simulations (counted into *out*);
    stop at the first screened violation. *stop*: checked every generation (e.g. a wall-clock budget).

    Besides the moves of the module docstring, a one-number step is followed up: a step that brought the
    child closer is tried again from the child at twice its length (a line search along that answer), and
    a step that did not is tried once in the opposite direction from the parent."""
    rng = random.Random(f"climb:{seed}:{prop}")
    niches = Niches(seeds)
    seen = {repr(i.case.scenario) for i in seeds}
    credit: dict[str, float] = {}
    follow: list[tuple[Individual, str, Fraction]] = []
    spent = generations = 0
    while spent < budget and not (stop is not None and stop()):
        generations += 1
        children: list[tuple[tuple[Gene, ...], Case, _Move]] = []
        while len(children) < min(BROOD, budget - spent):
            made = _follow_up(space, follow, seen) if follow and len(children) < BROOD // 2 else None
            if made is None:
                made = _child(space, niches, rng, credit, seen)
            if made is None:
                break
            children.append(made)
        if not children:
            break
        for genes, case, move in children:
            try:
                ev = evaluate(case, protocol, interp, batch=batch)
            except (ProvesafeError, ValueError, ArithmeticError, RuntimeError) as exc:
                out.errors += 1
                out.first_error = out.first_error or f"{exc.__class__.__name__}: {exc}"
                continue
            spent += 1
            out.examples += 1
            count_simulation(out, case, ev, prop)
            ind = Individual(genes, case, ev, margin_of(ev, prop))
            if ev.violates(prop):
                return ClimbResult(ind, generations)
            before = niches.best(move.parent.niche) if move.parent is not None else math.inf
            niches.add(ind)
            if move.parent is not None:
                niches.reward(move.parent.niche, before)
            if move.parent is None:
                continue
            if ind.margin < move.parent.margin:
                for k in move.changed:
                    credit[k] = credit.get(k, 0.0) + 1.0
                if move.step is not None:
                    follow.append((ind, move.step[0], 2 * move.step[1]))
            elif move.step is not None and not move.follow_up:
                follow.append((move.parent, move.step[0], -move.step[1]))
        del follow[:-BROOD]
    return ClimbResult(None, generations)


def _child(space: ScenarioSpace, niches: Niches, rng: random.Random, credit: dict[str, float],
           seen: set[str]) -> tuple[tuple[Gene, ...], Case, _Move] | None:
    """A new child (fresh, crossover or mutant) not screened before; None after five duplicates."""
    for _attempt in range(5):
        r = rng.random()
        move = _Move(None)
        p = niches.pick(rng) if r >= FRESH else None
        if p is None:
            values: dict[str, Any] = {}
        elif r < FRESH + CROSSOVER and len(niches.all()) > 1:
            b = _rank_pick([i for i in niches.all() if i is not p][:ELITE], rng)
            values, _ = mutate(crossover(p, b, rng), p.genes, rng, credit)
        else:
            values, changed = mutate(values_of(p.genes), p.genes, rng, credit)
            move = _Move(p, changed, _numeric_step(p, changed, values))
        made = _draw(space, values, random.Random(rng.getrandbits(64)), move, seen)
        if made is not None:
            return made
    return None


def _follow_up(space: ScenarioSpace, follow: list[tuple[Individual, str, Fraction]],
               seen: set[str]) -> tuple[tuple[Gene, ...], Case, _Move] | None:
    """The next queued line-search step that gives a case not screened before (None: none left)."""
    while follow:
        parent, key, delta = follow.pop(0)
        values = values_of(parent.genes)
        if key not in values:
            continue
        values[key] = Fraction(values[key]) + delta
        made = _draw(space, values, random.Random(0), _Move(parent, (key,), (key, delta), True), seen)
        if made is not None:
            return made
    return None


def _draw(space: ScenarioSpace, values: dict[str, Any], rng: random.Random, move: _Move,
          seen: set[str]) -> tuple[tuple[Gene, ...], Case, _Move] | None:
    chooser = GeneChooser(values, FreshChooser(rng))
    case = space.draw(chooser)
    key = repr(case.scenario)
    if key in seen:
        return None
    seen.add(key)
    return tuple(chooser.genes), case, move

"""A drawn scenario as a genome: every answer ``ScenarioSpace.draw`` got, keyed by its question.

``GeneChooser`` answers the draw's questions (``Chooser.choice`` / ``integer`` / ``number`` / ``bias``)
from a table of values where it has one, and from a fallback chooser otherwise, and records every
question with its domain and answer as a ``Gene``. Replaying the genes of a case draws the same case;
changing some of them (``climb.mutate``) draws a neighbour inside the same space, since every answer is
checked against the domain the draw asks with at that moment (a value outside it is clamped or drawn
again). Nothing here knows what a question means: the labels are the space's own.

Keys are ``label#n``, n counting earlier questions with the same label in the same draw (the front
vehicles of several lanes are asked the same questions).
"""

from __future__ import annotations

import random
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, TypeVar

from .choosers import Chooser, RandomChooser, grid_range, inside

T = TypeVar("T")


@dataclass(frozen=True)
class Gene:
    """One answered question: its key, kind (``choice``, ``integer``, ``number``, ``bias``), the domain it
    was asked with and the answer. domain: choice / bias: the options; integer: (lo, hi); number: (lo, hi,
    den, specials) [the field's unit]."""

    key: str
    kind: str
    domain: tuple[Any, ...]
    value: Any


class FreshChooser(RandomChooser):
    """Fresh answers for the hunter's neighbours: uniform like ``RandomChooser``, except that a number is a
    special value half of the time (when there are any) and a construction (``Chooser.bias``) is chosen
    among all its options, the hunter's own constructions included."""

    def number(self, lo: Fraction, hi: Fraction, den: int, label: str,
               specials: Sequence[Fraction] = ()) -> Fraction:
        sp_ = inside(specials, lo, hi)
        if sp_ and self.rng.random() < 0.5:
            return sp_[self.rng.randrange(len(sp_))]
        return super().number(lo, hi, den, label, specials)

    def bias(self, options: Sequence[T], label: str, uniform: Sequence[T]) -> T:
        return self.choice(options, label)


def snap(value: Fraction, lo: Fraction, hi: Fraction, den: int, specials: Sequence[Fraction]) -> Fraction:
    """*value* as an answer of ``number(lo, hi, den, specials)``: a special value inside [lo, hi] as it is,
    anything else clamped into [lo, hi] and rounded to the nearest point of the grid 1/den there."""
    if value in inside(specials, lo, hi):
        return value
    a, b = grid_range(lo, hi, den)
    if a > b:
        return lo
    k = min(b, max(a, round(value * den)))
    return Fraction(k, den)


class GeneChooser(Chooser):
    """Answers from *values* (key -> answer) where the key is asked and its answer lies in the domain asked
    with, otherwise from *fallback*; records every answer as a ``Gene`` in ``genes``."""

    def __init__(self, values: dict[str, Any], fallback: Chooser) -> None:
        self.values = values
        self.fallback = fallback
        self.genes: list[Gene] = []
        self._seen: dict[str, int] = {}

    def _key(self, label: str) -> str:
        n = self._seen.get(label, 0)
        self._seen[label] = n + 1
        return f"{label}#{n}"

    def _record(self, key: str, kind: str, domain: tuple[Any, ...], value: Any) -> Any:
        self.genes.append(Gene(key, kind, domain, value))
        return value

    def choice(self, options: Sequence[T], label: str) -> T:
        key = self._key(label)
        v = self.values.get(key, _MISSING)
        if v is _MISSING or v not in options:
            v = self.fallback.choice(options, label)
        return self._record(key, "choice", tuple(options), v)  # type: ignore[no-any-return]

    def integer(self, lo: int, hi: int, label: str) -> int:
        key = self._key(label)
        v = self.values.get(key, _MISSING)
        if v is _MISSING or not isinstance(v, int):
            v = self.fallback.integer(lo, hi, label)
        return self._record(key, "integer", (lo, hi), max(lo, min(hi, v)))  # type: ignore[no-any-return]

    def number(self, lo: Fraction, hi: Fraction, den: int, label: str,
               specials: Sequence[Fraction] = ()) -> Fraction:
        key = self._key(label)
        v = self.values.get(key, _MISSING)
        v = self.fallback.number(lo, hi, den, label, specials) if v is _MISSING else snap(Fraction(v), lo, hi, den,
                                                                                         specials)
        return self._record(key, "number", (lo, hi, den, tuple(specials)), v)  # type: ignore[no-any-return]

    def bias(self, options: Sequence[T], label: str, uniform: Sequence[T]) -> T:
        key = self._key(label)
        v = self.values.get(key, _MISSING)
        if v is _MISSING or v not in options:
            v = self.fallback.bias(options, label, uniform)
        return self._record(key, "bias", tuple(options), v)  # type: ignore[no-any-return]


class RecordingChooser(GeneChooser):
    """Every answer from *base* (e.g. ``HypothesisChooser``), recorded as genes."""

    def __init__(self, base: Chooser) -> None:
        super().__init__({}, base)


class _Missing:
    pass


_MISSING: Any = _Missing()


def values_of(genes: Sequence[Gene]) -> dict[str, Any]:
    """The key -> answer table of *genes* (what ``GeneChooser`` replays)."""
    return {g.key: g.value for g in genes}


def fresh(seed: int) -> FreshChooser:
    """A seeded ``FreshChooser``."""
    return FreshChooser(random.Random(seed))

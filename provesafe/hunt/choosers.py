"""The samplers of the scenario space: every scenario is built by answering a Chooser's questions.

``ScenarioSpace.draw`` asks for each dimension of the space through one ``Chooser``; the chooser decides
how it is answered: ``RandomChooser`` uniformly (the random-search baseline), ``ScriptedChooser`` from a
script (the corner examples), ``mixture.HypothesisChooser`` through Hypothesis (the hunter).
"""

from __future__ import annotations

import math
import random
import re
from collections.abc import Sequence
from fractions import Fraction
from typing import Any, TypeVar

T = TypeVar("T")


class Chooser:
    """Makes the choices that build one scenario.

    choice / integer / number: a dimension of the scenario space (the random baseline draws it
    uniformly); number(lo, hi, den, specials): a point of [lo, hi] on the grid 1/den, where the hunter
    may prefer the ``specials`` (boundary and corner values, all inside [lo, hi]) and the random
    baseline ignores them. bias(options, uniform): a construction the hunter may choose (e.g. "brake
    to rest") that is one particular way of filling dimensions the space has anyway; the random
    baseline always takes one of ``uniform`` (the generic construction), so it draws uniformly from
    the same space and never benefits from the hunter's constructions.
    """

    def choice(self, options: Sequence[T], label: str) -> T:  # pragma: no cover - interface
        raise NotImplementedError

    def integer(self, lo: int, hi: int, label: str) -> int:  # pragma: no cover - interface
        raise NotImplementedError

    def number(self, lo: Fraction, hi: Fraction, den: int, label: str,
               specials: Sequence[Fraction] = ()) -> Fraction:  # pragma: no cover - interface
        raise NotImplementedError

    def bias(self, options: Sequence[T], label: str, uniform: Sequence[T]) -> T:  # pragma: no cover
        raise NotImplementedError


def grid_range(lo: Fraction, hi: Fraction, den: int) -> tuple[int, int]:
    """The first and last index k of the grid points k/den inside [lo, hi]."""
    return math.ceil(lo * den), math.floor(hi * den)


def inside(specials: Sequence[Fraction], lo: Fraction, hi: Fraction) -> list[Fraction]:
    """The special values that lie in [lo, hi], first occurrences in order."""
    out: list[Fraction] = []
    for s in specials:
        if lo <= s <= hi and s not in out:
            out.append(s)
    return out


class RandomChooser(Chooser):
    """Uniform choices from a seeded ``random.Random`` (the random-search baseline)."""

    def __init__(self, rng: random.Random) -> None:
        self.rng = rng

    def choice(self, options: Sequence[T], label: str) -> T:
        return options[self.rng.randrange(len(options))]

    def integer(self, lo: int, hi: int, label: str) -> int:
        return self.rng.randint(lo, hi)

    def number(self, lo: Fraction, hi: Fraction, den: int, label: str,
               specials: Sequence[Fraction] = ()) -> Fraction:
        a, b = grid_range(lo, hi, den)
        return Fraction(self.rng.randint(a, b), den) if a <= b else lo

    def bias(self, options: Sequence[T], label: str, uniform: Sequence[T]) -> T:
        return self.choice(uniform, label)


class ScriptedChooser(Chooser):
    """Answers from a script (label -> value); an unscripted choice takes its first option / first
    special. Builds the hunter's protocol-derived corner examples from the same ``draw``."""

    def __init__(self, script: dict[str, Any]) -> None:
        self.script = script

    def _get(self, label: str, default: Any) -> Any:
        for key in (label, re.sub(r"\[\d+\]", "", label)):
            if key in self.script:
                return self.script[key]
        return default

    def choice(self, options: Sequence[T], label: str) -> T:
        v = self._get(label, options[0])
        return v if v in options else options[0]  # type: ignore[no-any-return]

    def integer(self, lo: int, hi: int, label: str) -> int:
        return max(lo, min(hi, int(self._get(label, lo))))

    def number(self, lo: Fraction, hi: Fraction, den: int, label: str,
               specials: Sequence[Fraction] = ()) -> Fraction:
        sp_ = inside(specials, lo, hi)
        v = Fraction(self._get(label, sp_[0] if sp_ else lo))
        return max(lo, min(hi, v))

    def bias(self, options: Sequence[T], label: str, uniform: Sequence[T]) -> T:
        return self.choice(options, label)

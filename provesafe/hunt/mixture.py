"""The hunter's draws: every numeric field from a 50/50 mixture of boundary-biased and uniform draws.

``HypothesisChooser`` answers ``ScenarioSpace.draw``'s questions through Hypothesis (so a failing scenario
shrinks towards the first option of every choice); ``uniform_index`` is the uniform half of the mixture.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction
from typing import Any, TypeVar

from .choosers import Chooser, grid_range, inside

T = TypeVar("T")


UNIFORM_RADIX = 256
"""Hypothesis draws an integer of [0, r) for r <= 256 (nearly) uniformly (its integer distribution is
uniform on [-256, 256], plus the bounds now and then); a wider uniform draw is made of such digits."""


def uniform_index(n: int) -> Any:
    """A Hypothesis strategy of an integer of [0, n), (nearly) uniform, that shrinks towards 0.

    Hypothesis' own ``st.integers(0, n - 1)`` is far from uniform for n > 256: most of its mass lies
    in [0, 256) (e.g. speeds below 2.56 m/s on the 1/100 m/s grid). Here the index is k digits of a
    radix b <= 256 (b^k >= n, b as small as possible), each digit drawn from ``st.integers(0, b - 1)``;
    a composition >= n is drawn again (twice at most, then folded modulo n), so every index has the
    same weight up to that rare fold and Hypothesis' own preference for the digits 0 and b - 1."""
    from hypothesis import strategies as st

    if n <= UNIFORM_RADIX:
        return st.integers(0, max(0, n - 1))
    k = 1
    while UNIFORM_RADIX**k < n:
        k += 1
    b = math.ceil(n ** (1 / k))
    while b**k < n:
        b += 1
    while (b - 1) ** k >= n:
        b -= 1
    digit = st.integers(0, b - 1)

    @st.composite
    def _index(draw: Any) -> int:
        value = 0
        for _ in range(3):
            value = 0
            for _ in range(k):
                value = value * b + draw(digit)
            if value < n:
                return value
        return value % n

    return _index()


class HypothesisChooser(Chooser):
    """Choices drawn through Hypothesis' ``st.data()`` (so they shrink towards the first option).

    number: a MIXTURE, chosen per field by a Hypothesis choice (so it shrinks towards the first):
    with probability 1/2 a boundary-biased draw -- one of the special values (boundary and corner
    values, shrinking towards the first) or Hypothesis' own integer draw on the grid (which favours
    offsets of a few grid steps from the lower end, and the two ends: a slack of a few mm, a short
    segment), half and half -- and with probability 1/2 a uniform draw on the grid
    (``uniform_index``: the random baseline's own distribution for that field).

    Why. Boundary-biased draws alone find bugs at boundaries and corners with few simulations but
    leave the interior of a range nearly empty: fewer than 1 in 100 of the leader speeds they drew
    lay in the 4 m/s band around 24.5 m/s (uniform draws: 1 in 10.5; measured over 2000 draws), so a
    bug that shows only while a speed is inside such a band was found later than by uniform random
    search, or not at all. Which kind of bug a protocol has is unknown beforehand, so each field gives
    the two kinds of draw equal weight: per field the hunter then draws any interior value about half
    as often as uniform search (measured: 4.5 % of leader speeds in that band) and any special value
    half as often as the boundary sampler did (p = 1/2 minimises the worse of the two slow-downs).
    Because the choice is made per field, a scenario can also combine an interior value in one field
    with boundary values in others (an interior speed with a zero slack), which neither sampler alone
    produces often. Nothing here depends on a protocol: the same mixture serves every numeric field of
    ``ScenarioSpace``.
    Shrinking moves a field to the boundary-biased draw, there to the specials, and otherwise towards
    smaller uniform digits (the lower end), so counterexamples stay readable."""

    def __init__(self, data: Any) -> None:
        self.data = data

    def choice(self, options: Sequence[T], label: str) -> T:
        from hypothesis import strategies as st

        return self.data.draw(st.sampled_from(list(options)), label=label)  # type: ignore[no-any-return]

    def integer(self, lo: int, hi: int, label: str) -> int:
        from hypothesis import strategies as st

        return self.data.draw(st.integers(lo, hi), label=label)  # type: ignore[no-any-return]

    def number(self, lo: Fraction, hi: Fraction, den: int, label: str,
               specials: Sequence[Fraction] = ()) -> Fraction:
        from hypothesis import strategies as st

        sp_ = inside(specials, lo, hi)
        a, b = grid_range(lo, hi, den)
        if a > b:
            return self.data.draw(st.sampled_from(sp_) if sp_ else st.just(lo), label=label)  # type: ignore[no-any-return]
        if self.data.draw(st.booleans(), label=f"{label}: uniform"):
            k = self.data.draw(uniform_index(b - a + 1), label=label)
            return Fraction(a + k, den)
        near = st.integers(a, b).map(lambda k: Fraction(k, den))
        strat = st.one_of(st.sampled_from(sp_), near) if sp_ else near
        return self.data.draw(strat, label=label)  # type: ignore[no-any-return]

    def bias(self, options: Sequence[T], label: str, uniform: Sequence[T]) -> T:
        return self.choice(options, label)

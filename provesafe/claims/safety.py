"""What "safe" means: the collision and min-gap predicates on a gap, per the ``safe`` reading (Theorems 1-4).

A ``GapPredicate`` says when a gap [m] is unsafe: ``gap <= threshold`` (``strict=False``) or ``gap <
threshold`` (``strict=True``). ``collision`` follows the reading ``safe``: ``positive-gap`` (point vehicles:
gap <= 0), ``min-gap`` (gap < d_min) or ``length`` (gap <= the vehicle length L, bumper to bumper);
``min_gap`` is the minimal-gap property (gap < d_min) on every reading. The monitors, the hunter's scores
and the prove obligations all take their thresholds from here.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from ..errors import InvalidParams
from ..interpretations import Interpretation
from ..params import Params


@dataclass(frozen=True)
class GapPredicate:
    """A gap is unsafe when ``gap <= threshold`` (``gap < threshold`` when strict); threshold in m, exact."""

    property: str
    threshold: Fraction
    strict: bool
    reading: str

    def unsafe(self, margin: Any) -> Any:
        """Whether a margin gap - threshold [m] (any number kind) is a violation of the predicate."""
        return margin < 0 if self.strict else margin <= 0


def collision(interp: Interpretation, params: Params) -> GapPredicate:
    """The collision predicate under the ``safe`` reading (module docstring)."""
    reading = interp.get("safe")
    if reading == "min-gap":
        return GapPredicate("collision", params.d_min, True, reading)
    if reading == "length":
        if params.vehicle_length is None:
            raise InvalidParams("the reading safe=length needs the vehicle length", source=params.source,
                                field="vehicle_length", value=None,
                                hint="Add vehicle_length = 4.5 (m) to the params file, or choose another reading "
                                     "of 'safe' (positive-gap, min-gap).")
        return GapPredicate("collision", params.vehicle_length, False, reading)
    return GapPredicate("collision", Fraction(0), False, reading)


def min_gap(params: Params) -> GapPredicate:
    """The minimal-gap property: gap < d_min is a violation (every reading)."""
    return GapPredicate("min-gap", params.d_min, True, "min-gap")

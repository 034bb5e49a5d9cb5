"""What deciding one certify problem gave: its cells, counts, volume fractions and counterexamples."""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

from ..verdict import Verdict
from .cells import CERTIFIED, REFUTED, UNKNOWN, VACUOUS, Cell
from .margins import Problem


@dataclass
class Outcome:
    """What deciding one problem gave (before it is reported once per reading)."""

    problem: Problem
    cells: list[Cell]
    counts: dict[str, int]
    volume: dict[str, Fraction]
    counterexamples: list[dict[str, Any]]
    worst: dict[str, Any] | None
    seconds: float
    notes: list[str] = field(default_factory=list)
    crosscheck: dict[str, Any] = field(default_factory=dict)
    edges: list[list[Fraction]] = field(default_factory=list)

    @property
    def verdict(self) -> Verdict:
        if self.counterexamples:
            return Verdict.REFUTED
        if self.counts[UNKNOWN] == 0 and self.counts[REFUTED] == 0 and self.counts[CERTIFIED] + self.counts[VACUOUS]:
            return Verdict.CERTIFIED
        return Verdict.UNKNOWN

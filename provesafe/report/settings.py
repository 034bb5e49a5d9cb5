"""The budgets and stages of a report run (``Settings``): deterministic for a seed."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

STAGES = ("prove", "certify", "hunt", "scenarios")


@dataclass
class Settings:
    """The budgets of a report run (all deterministic for a seed)."""

    seed: int = 0
    hunt_examples: int = 60
    certify_cells: int = 24
    certify_depth: int = 4
    short_scenarios: bool = True
    stages: tuple[str, ...] = STAGES
    workers: int = 2
    known_dir: str | None = None
    """A counterexample folder (``<protocol>/<property>/*.json``) whose files of this protocol the hunt
    replays first, like Hypothesis's example database (None: none)."""
    obligations: tuple[str, ...] = ()
    """The prove obligations to decide (empty: all); small reports and audits for tests."""
    in_process: bool = False
    """Run the stages one after another in this process instead of one fresh process per stage: a grid report
    runs one parameter set per worker (a daemonic Dask or pool worker cannot start processes of its own)."""

    def to_dict(self) -> dict[str, Any]:
        return {"seed": self.seed, "hunt_examples": self.hunt_examples, "certify_cells": self.certify_cells,
                "certify_depth": self.certify_depth, "short_scenarios": self.short_scenarios,
                "stages": list(self.stages), "known_dir": self.known_dir,
                **({"obligations": list(self.obligations)} if self.obligations else {})}

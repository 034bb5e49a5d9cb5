"""What a hunt did: per-property outcomes (``PropertyHunt``) and the whole hunt (``HuntResult``)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

from .counterexample import Counterexample, ReplayResult
from .phases import ReplayPhase
from .terms import Case


@dataclass
class PropertyHunt:
    """The hunt for one property.

    status: ``new`` (a confirmed counterexample not stored before), ``known`` (a stored one
    reproduces, or the same one was re-found), ``none`` (nothing found within the budget),
    ``float-only`` (float runs violated it but no exact replay confirmed it).
    examples: scenarios Hypothesis generated (test calls, shrinking included); simulations, slots:
    simulator runs (batch_simulations of them on the batch screening path) and slots simulated;
    first_hit: the simulation count at the first (float) violation; best_margin: the smallest score
    reached [m]; climb_margin: the smallest margin the climb steers by (``score.climb_margins``) [m].
    """

    property: str
    status: str = "none"
    examples: int = 0
    simulations: int = 0
    batch_simulations: int = 0
    slots: int = 0
    errors: int = 0
    first_error: str | None = None
    first_hit: int | None = None
    first_hit_seconds: float | None = None
    started: float = field(default_factory=time.perf_counter, repr=False)
    best_margin: float = math.inf
    best_kind: str | None = None
    climb_margin: float = math.inf
    counterexample: Counterexample | None = None
    replay: ReplayResult | None = None
    file: str | None = None
    phases: list[str] = field(default_factory=list)
    stopped: str | None = None
    seconds: float = 0.0
    message: str = ""

    def to_dict(self) -> dict[str, Any]:
        cx = self.counterexample
        return {"property": self.property, "status": self.status, "examples": self.examples,
                "simulations": self.simulations, "batch_simulations": self.batch_simulations, "slots": self.slots,
                "errors": self.errors,
                "first_error": self.first_error, "first_hit": self.first_hit,
                "first_hit_seconds": None if self.first_hit_seconds is None else round(self.first_hit_seconds, 3),
                "best_margin": self.best_margin if math.isfinite(self.best_margin) else None,
                "best_kind": self.best_kind,
                "climb_margin": self.climb_margin if math.isfinite(self.climb_margin) else None,
                "file": self.file, "phases": self.phases, "stopped": self.stopped,
                "seconds": round(self.seconds, 3), "message": self.message,
                "counterexample": None if cx is None else cx.to_dict(self.replay)}


@dataclass
class HuntResult:
    """Everything a hunt did, per property, and the files it wrote."""

    protocol: str
    protocol_hash: str
    params: list[str]
    interpretation: str
    seed: int
    max_examples: int
    budget_s: float | None
    deterministic: bool
    scenario_kinds: tuple[str, ...]
    properties: dict[str, PropertyHunt]
    stored: ReplayPhase
    files_written: list[str]
    seconds: float
    phases_run: list[str]

    @property
    def examples(self) -> int:
        return sum(p.examples for p in self.properties.values())

    @property
    def simulations(self) -> int:
        return sum(p.simulations for p in self.properties.values())

    @property
    def slots(self) -> int:
        return sum(p.slots for p in self.properties.values())

    @property
    def new_violations(self) -> list[PropertyHunt]:
        return [p for p in self.properties.values() if p.status == "new"]

    @property
    def known_violations(self) -> list[PropertyHunt]:
        return [p for p in self.properties.values() if p.status == "known"]

    def to_dict(self) -> dict[str, Any]:
        return {"engine": "hunt", "protocol": self.protocol, "protocol_hash": self.protocol_hash,
                "params": self.params, "interpretation": self.interpretation, "seed": self.seed,
                "max_examples": self.max_examples, "budget_s": self.budget_s, "deterministic": self.deterministic,
                "scenario_kinds": list(self.scenario_kinds), "examples": self.examples,
                "simulations": self.simulations, "slots": self.slots, "seconds": round(self.seconds, 3),
                "phases_run": self.phases_run, "files_written": self.files_written,
                "stored": [s.to_dict() for s in self.stored.stored],
                "new": [p.property for p in self.new_violations], "known": [p.property for p in self.known_violations],
                "properties": {k: p.to_dict() for k, p in self.properties.items()}}

    def text(self) -> str:
        """A readable report; 'nothing found' always says how much was searched, never 'safe'."""
        lines = [f"hunt {self.protocol} (hash {self.protocol_hash}), params {', '.join(self.params)}, "
                 f"interpretation {self.interpretation}, seed {self.seed}, max {self.max_examples} examples per "
                 f"property" + (f", budget {self.budget_s:g} s (wall clock: not deterministic)"
                                if self.budget_s is not None else " (deterministic)")]
        if self.stored.stored:
            rep = sum(1 for s in self.stored.stored if s.result is not None and s.result.reproduces)
            bad = sum(1 for s in self.stored.stored if s.error)
            lines.append(f"replayed {len(self.stored.stored)} stored counterexample(s): {rep} reproduce"
                         + (f", {bad} malformed" if bad else ""))
        for p in self.properties.values():
            searched = (f"{p.examples} examples, {p.simulations} simulations, {p.slots:,} slots, kinds "
                        f"{', '.join(self.scenario_kinds)}")
            if p.status == "new":
                lines.append(f"  {p.property}: NEW violation, exactly replayed: {p.message} -> {p.file}")
            elif p.status == "known":
                lines.append(f"  {p.property}: known violation reproduces: {p.message}")
            elif p.status == "float-only":
                lines.append(f"  {p.property}: float runs violated it but the exact replay did not confirm it "
                             f"(not written); {searched}")
            else:
                best = f"{p.best_margin:.6g} m" if math.isfinite(p.best_margin) else "n/a"
                lines.append(f"  {p.property}: no violation found in {searched}; smallest margin reached {best}. "
                             "This is a bounded search, not evidence of safety.")
            if p.errors:
                lines.append(f"    {p.errors} scenario(s) could not be simulated; first: {p.first_error}")
            if p.stopped:
                lines.append(f"    stopped early: {p.stopped}")
        lines.append(f"{self.simulations} simulations ({self.slots:,} slots) in {self.seconds:.1f} s; files written: "
                     f"{len(self.files_written)}")
        return "\n".join(lines)


def count_simulation(out: PropertyHunt, case: Case, ev: Any, prop: str) -> None:
    """Count one simulation of *case* into *out*: simulations, batch share, slots, smallest margin."""
    out.simulations += 1
    out.batch_simulations += ev.path == "batch"
    out.slots += case.scenario.steps
    score = ev.scores.get(prop, math.inf)
    if score < out.best_margin:
        out.best_margin, out.best_kind = score, case.kind
    out.climb_margin = min(out.climb_margin, ev.climb.get(prop, math.inf))


def merge(ph: PropertyHunt, more: PropertyHunt) -> None:
    """Add a further search's counts to *ph* (the first hit stays the first one seen)."""
    for name in ("examples", "simulations", "batch_simulations", "slots", "errors"):
        setattr(ph, name, getattr(ph, name) + getattr(more, name))
    ph.first_error = ph.first_error or more.first_error
    if more.best_margin < ph.best_margin:
        ph.best_margin, ph.best_kind = more.best_margin, more.best_kind
    ph.climb_margin = min(ph.climb_margin, more.climb_margin)
    ph.phases += [p for p in more.phases if p not in ph.phases]
    ph.stopped = more.stopped or ph.stopped
    ph.status = "none"

"""The hunter's phases, run in order as Hypothesis runs its own (explicit, reuse, generate, target,
shrink): replay the stored counterexamples of the protocol first, then generate, target the smallest
margin, shrink, re-check exactly, write.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import ProvesafeError
from ..interpretations import Interpretation
from ..params import Params
from ..protocol import Protocol
from .counterexample import Counterexample, ReplayResult, iter_files, load_counterexample, replay

PHASES = ("replay", "corners", "generate", "target", "shrink", "exact-check", "write")
"""replay: stored counterexamples of this protocol re-run exactly; corners: the protocol-derived
corner examples (``ScenarioSpace.corners``: hypothesis boundary, hardest admissible braking,
largest feasible MPC move), screened in order, at most half the example budget; generate: Hypothesis draws
scenarios; target: ``hypothesis.target()`` climbs towards the smallest margin; shrink: a failing
scenario is shrunk and cut after its first violation; exact-check: it is replayed in Fraction
arithmetic (multi-lane: a turning vehicle's pose as ball enclosures, i.e. interval arithmetic); write:
the confirmed counterexample is written (unless already stored)."""


@dataclass
class StoredReplay:
    """One stored counterexample of the hunted protocol, replayed exactly.

    applies: it is for the same params values and interpretation as the hunt (so a reproducing one
    makes its property a *known* violation).
    """

    path: str
    counterexample: Counterexample | None
    result: ReplayResult | None
    applies: bool
    error: str | None = None

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"path": self.path, "applies": self.applies, "error": self.error}
        if self.counterexample is not None:
            d["property"] = self.counterexample.property
        if self.result is not None:
            d["reproduces"] = self.result.reproduces
            d["message"] = self.result.message
        return d


@dataclass
class ReplayPhase:
    """The outcome of the replay phase: every stored file of the protocol, and the known violations."""

    stored: list[StoredReplay] = field(default_factory=list)

    def known(self, prop: str) -> list[StoredReplay]:
        return [s for s in self.stored if s.applies and s.result is not None and s.result.reproduces
                and s.result.identical and s.counterexample is not None and s.counterexample.property == prop]


def _same_params(a: Params, b: Params) -> bool:
    da, db = a.to_dict(), b.to_dict()
    da.pop("name", None)
    db.pop("name", None)
    return da == db


def replay_stored(protocol: Protocol, params: list[Params], interp: Interpretation, out_dir: str | Path,
                  properties: tuple[str, ...]) -> ReplayPhase:
    """Replay (exactly) every stored counterexample of *protocol* (same id and definition hash) under
    ``out_dir/<protocol id>/``; a malformed file is reported, not fatal."""
    phase = ReplayPhase()
    root = Path(out_dir) / protocol.id
    if not root.is_dir():
        return phase
    phash = protocol.hash()
    for path in iter_files(root):
        try:
            cx = load_counterexample(path)
        except ProvesafeError as exc:
            phase.stored.append(StoredReplay(str(path), None, None, False, exc.paragraph()))
            continue
        if cx.protocol_hash != phash or cx.property not in properties:
            continue
        applies = cx.interpretation.name == interp.name and any(_same_params(cx.params, p) for p in params)
        result = replay(cx, protocol=protocol, source=str(path))
        phase.stored.append(StoredReplay(str(path), cx, result, applies))
    return phase

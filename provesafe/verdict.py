"""Verdicts and the records every engine returns.

``proved``: a symbolic or exact-rational argument covering every state and parameter named;
``certified``: a sound numeric certificate over the stated box, re-checked independently of any
solver; ``refuted``: a concrete counterexample replayed in exact rational arithmetic;
``unknown``: anything else, with the reason. Solver statuses map onto these in one place
(``provesafe.mpc.status``); nothing else rounds an ``unknown`` to an answer.
"""

from __future__ import annotations

import contextlib
import enum
import json
import os
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from .errors import EXIT_OK, EXIT_REFUTED, EXIT_UNDECIDED


class Verdict(enum.StrEnum):
    PROVED = "proved"
    CERTIFIED = "certified"
    REFUTED = "refuted"
    UNKNOWN = "unknown"

    def __str__(self) -> str:
        return self.value


@dataclass
class ObligationResult:
    """The decision of one claim under one interpretation."""

    id: str
    claim: str
    interpretation: dict[str, str]
    verdict: Verdict
    reason: str
    evidence: dict[str, Any] = field(default_factory=dict)
    counterexample: dict[str, Any] | None = None
    dims_ok: bool | None = None
    engine: str = ""
    seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["verdict"] = self.verdict.value
        return d


@dataclass
class EngineResult:
    """Everything one engine run decided, for one protocol and one parameter set."""

    engine: str
    protocol: str
    protocol_hash: str
    params: dict[str, Any]
    results: list[ObligationResult] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)

    def counts(self) -> dict[str, int]:
        out = {v.value: 0 for v in Verdict}
        for r in self.results:
            out[r.verdict.value] += 1
        return out

    def exit_code(self, *, require_decision: bool = False) -> int:
        """0 nothing refuted; 1 something refuted; 3 something undecided where a decision is required."""
        if any(r.verdict is Verdict.REFUTED for r in self.results):
            return EXIT_REFUTED
        if require_decision and any(r.verdict is Verdict.UNKNOWN for r in self.results):
            return EXIT_UNDECIDED
        return EXIT_OK

    def to_dict(self) -> dict[str, Any]:
        return {"engine": self.engine, "protocol": self.protocol, "protocol_hash": self.protocol_hash,
                "params": self.params, "counts": self.counts(), "meta": self.meta,
                "obligations": [r.to_dict() for r in self.results]}


def write_atomic(path: str | Path, text: str | bytes) -> None:
    """Write a file so that readers see the old content or the whole new one, never a part."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = text if isinstance(text, bytes) else text.encode("utf-8")
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, 0o644)  # mkstemp makes 0600 files; results are meant to be shared
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_json_atomic(path: str | Path, data: Any) -> None:
    write_atomic(path, json.dumps(data, indent=2, sort_keys=False) + "\n")

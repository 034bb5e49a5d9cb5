"""Certificates: the cells of every problem with exact bounds, written as JSON and re-checked.

``certificate(result)`` lists, per problem, the root-grid edges, every leaf cell (root index, the
splits that lead to it, exact ``"p/q"`` bounds, status, the lower bound the engine found) and the
summary. ``check(data)`` re-verifies it without the float code: it rebuilds each problem from the
protocol and parameters, confirms the protocol hash, rebuilds every cell's bounds from the edges
and splits, confirms that the cells tile the box (a complete split tree over the root grid),
re-bounds every certified cell in exact rational interval arithmetic (``exact``: monotone corners, exact
intervals, and the case-split sign argument ``exact.split_certifies``; a cell these cannot close is bisected
up to ``EXACT_SPLITS`` levels) -- it never uses the float code nor the engine's ``grid`` stage, so a cell
certified there is re-proved by different means -- replays every counterexample
exactly, and recomputes the counts and volume fractions.
"""

from __future__ import annotations

import gzip
import itertools
import json
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

from ..errors import InvalidCertificate, ProvesafeError
from ..interpretations import Interpretation
from ..params import fstr, params_from_mapping
from ..verdict import EngineResult
from . import exact
from .cells import CERTIFIED, REFUTED, UNKNOWN, VACUOUS, Cell
from .margins import CLAIMS, Problem, build_problem

FORMAT = "provesafe-certificate"
VERSION = 1
EXACT_SPLITS = 4
STATUSES = (CERTIFIED, REFUTED, UNKNOWN, VACUOUS)
HINT = "A certificate is written by `provesafe certify --out DIR` (DIR/<params>.certificate.json)."


def _q(text: Any, where: str) -> Fraction:
    if not isinstance(text, str):
        raise InvalidCertificate("must be an exact rational as a string \"p/q\"", field=where, value=text, hint=HINT)
    try:
        if "/" in text:
            num, den = text.split("/")
            return Fraction(int(num), int(den))
        return Fraction(int(text))
    except (ValueError, ZeroDivisionError):
        raise InvalidCertificate("is not an exact rational \"p/q\"", field=where, value=text, hint=HINT) from None


def cell_record(cell: Cell) -> dict[str, Any]:
    return {"root": list(cell.root), "splits": [[d, fstr(t), side] for d, t, side in cell.splits],
            "bounds": [[fstr(lo), fstr(hi)] for lo, hi in cell.bounds], "status": cell.status,
            "lower": None if cell.lower is None or not math.isfinite(cell.lower) else fstr(Fraction(cell.lower)),
            "method": cell.method, "point": None if cell.point is None else [fstr(x) for x in cell.point],
            "margin": cell.worst_label}


def certificate(result: EngineResult, protocol_origin: str | None = None) -> dict[str, Any]:
    """The certificate of a ``certify(..., keep_cells=True)`` result (one entry per distinct problem)."""
    outcomes = result.meta.get("_outcomes")
    if outcomes is None:
        raise ValueError("run certify(..., keep_cells=True) to keep the cells")
    readings: dict[str, list[str]] = {}
    for r in result.results:
        readings.setdefault(r.evidence["fingerprint"], []).append(r.id)
    problems = []
    for fp, o in outcomes.items():
        p: Problem = o.problem
        problems.append({
            "id": p.id, "claim": p.claim, "rule_key": p.rule_key, "leader": p.leader,
            "interpretation": p.interpretation.to_dict(), "obligations": readings.get(fp, []),
            "names": list(p.names), "box": [[fstr(lo), fstr(hi)] for lo, hi in p.box],
            "edges": [[fstr(x) for x in e] for e in o.edges],
            "margins": {k: str(m) for k, m in p.margins.items()},
            "cells": [cell_record(c) for c in o.cells],
            "summary": {"counts": dict(o.counts), "volume_fraction": {k: fstr(v) for k, v in o.volume.items()}},
        })
    return {"format": FORMAT, "version": VERSION,
            "protocol": {"id": result.protocol, "hash": result.protocol_hash, "origin": protocol_origin},
            "params": result.params, "problems": problems}


@dataclass
class CheckResult:
    """The outcome of re-checking a certificate."""

    valid: bool
    problems: int = 0
    cells: int = 0
    certified_checked: int = 0
    failures: list[str] = field(default_factory=list)
    seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"valid": self.valid, "problems": self.problems, "cells": self.cells,
                "certified_checked": self.certified_checked, "failures": self.failures[:50],
                "seconds": self.seconds}


def load(path: str | Path) -> dict[str, Any]:
    """Read a certificate file (InvalidCertificate when it is not JSON of the right format)."""
    src = str(path)
    try:
        raw = Path(path).read_bytes()
        if raw[:2] == b"\x1f\x8b":  # a gzip file (reports write their certificates compressed)
            raw = gzip.decompress(raw)
        data = json.loads(raw.decode("utf-8"))
    except FileNotFoundError:
        raise InvalidCertificate("the file does not exist", source=src, hint=HINT) from None
    except (OSError, EOFError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InvalidCertificate(f"is not a readable JSON file ({exc.__class__.__name__})", source=src,
                                 hint=HINT) from None
    _require(isinstance(data, dict), "(top level)", "must be a JSON object", None)
    _require(data.get("format") == FORMAT, "format", f"must be {FORMAT!r}", data.get("format"))
    _require(data.get("version") == VERSION, "version", f"must be {VERSION}", data.get("version"))
    for key, kind in (("protocol", dict), ("params", dict), ("problems", list)):
        _require(isinstance(data.get(key), kind), key, f"must be a JSON {kind.__name__}", None)
    return data


def _require(ok: bool, where: str, message: str, value: Any) -> None:
    if not ok:
        raise InvalidCertificate(message, field=where, value=value, hint=HINT)


def _cells_of(entry: Mapping[str, Any], i: int, dims: int) -> list[dict[str, Any]]:
    cells = entry.get("cells")
    _require(isinstance(cells, list) and bool(cells), f"problems[{i}].cells", "must be a non-empty list", None)
    assert isinstance(cells, list)
    for j, c in enumerate(cells):
        where = f"problems[{i}].cells[{j}]"
        _require(isinstance(c, dict), where, "must be an object", None)
        _require(c.get("status") in STATUSES, f"{where}.status", f"must be one of {', '.join(STATUSES)}",
                 c.get("status"))
        _require(isinstance(c.get("root"), list) and len(c["root"]) == dims
                 and all(isinstance(x, int) for x in c["root"]), f"{where}.root", f"must be {dims} integers", None)
        _require(isinstance(c.get("splits"), list), f"{where}.splits", "must be a list", None)
        _require(isinstance(c.get("bounds"), list) and len(c["bounds"]) == dims, f"{where}.bounds",
                 f"must be {dims} pairs", None)
    return cells


def _rebuild(entry: Mapping[str, Any], cell: Mapping[str, Any], edges: Sequence[Sequence[Fraction]],
             where: str) -> tuple[tuple[Fraction, Fraction], ...]:
    bounds = []
    for d, k in enumerate(cell["root"]):
        if not 0 <= k < len(edges[d]) - 1:
            raise _Bad(f"{where}: root index {k} is outside the grid")
        bounds.append((edges[d][k], edges[d][k + 1]))
    for s in cell["splits"]:
        if not (isinstance(s, list) and len(s) == 3 and isinstance(s[0], int) and s[2] in (0, 1)):
            raise InvalidCertificate("must be [dimension, \"p/q\", side 0|1]", field=f"{where}.splits", value=s,
                                     hint=HINT)
        d, t, side = s[0], _q(s[1], f"{where}.splits"), s[2]
        if not 0 <= d < len(bounds):
            raise _Bad(f"{where}: split dimension {d} does not exist")
        lo, hi = bounds[d]
        if not lo < t < hi:
            raise _Bad(f"{where}: split point {fstr(t)} is not inside ({fstr(lo)}, {fstr(hi)})")
        bounds[d] = (lo, t) if side == 0 else (t, hi)
    stated = tuple((_q(a, f"{where}.bounds"), _q(b, f"{where}.bounds")) for a, b in cell["bounds"])
    if stated != tuple(bounds):
        raise _Bad(f"{where}: the stated bounds {[[fstr(a), fstr(b)] for a, b in stated]} are not the bounds "
                   f"{[[fstr(a), fstr(b)] for a, b in bounds]} its root index and splits give")
    return stated


class _Bad(Exception):
    """A cell (or the tiling) fails the check."""


def _tiles(paths: list[list[tuple[int, str, int]]], where: str) -> None:
    """The leaves of one root cell form a complete binary split tree."""
    if len(paths) == 1 and not paths[0]:
        return
    if any(not p for p in paths):
        raise _Bad(f"{where}: a cell and a sub-cell of it are both listed")
    first = {(p[0][0], p[0][1]) for p in paths}
    if len(first) != 1:
        raise _Bad(f"{where}: sibling cells disagree on the split")
    for side in (0, 1):
        sub = [p[1:] for p in paths if p[0][2] == side]
        if not sub:
            raise _Bad(f"{where}: the {'lower' if side == 0 else 'upper'} half of a split is missing")
        _tiles(sub, where)


def _certified_ok(problem: Problem, cell: tuple[tuple[Fraction, Fraction], ...], splits: int = EXACT_SPLITS) -> bool:
    return all(_margin_ok(m, problem.names, cell, splits) for m in problem.margins.values())


def _margin_ok(m: Any, names: Sequence[str], cell: tuple[tuple[Fraction, Fraction], ...], splits: int) -> bool:
    try:
        piece = exact.exact_case(m, names, cell)
        if exact.lower_bound(piece, names, cell).lo >= 0 or exact.split_certifies(piece, names, cell):
            return True
    except exact.ExactUnsupported:
        return False
    if splits <= 0:
        return False
    d = max(range(len(cell)), key=lambda i: cell[i][1] - cell[i][0])
    lo, hi = cell[d]
    mid = (lo + hi) / 2
    left = tuple((lo, mid) if i == d else b for i, b in enumerate(cell))
    right = tuple((mid, hi) if i == d else b for i, b in enumerate(cell))
    return _margin_ok(m, names, left, splits - 1) and _margin_ok(m, names, right, splits - 1)


def check(data: Mapping[str, Any]) -> CheckResult:
    """Re-verify a loaded certificate (see the module docstring)."""
    from ..catalog import get_protocol
    from .run import replay

    t0 = time.perf_counter()
    proto_info = data["protocol"]
    try:
        protocol = get_protocol(proto_info.get("origin") or proto_info.get("id") or "")
        params = params_from_mapping(data["params"], source="certificate")
    except ProvesafeError as exc:
        raise InvalidCertificate(f"the protocol or the parameters cannot be rebuilt: {exc.message}",
                                 field="protocol/params", hint=HINT) from None
    out = CheckResult(valid=True)
    if protocol.hash() != proto_info.get("hash"):
        out.failures.append(f"protocol hash {protocol.hash()} differs from the certificate's {proto_info.get('hash')}")
    for i, entry in enumerate(data["problems"]):
        where = f"problems[{i}]"
        _require(isinstance(entry, dict), where, "must be an object", None)
        _require(entry.get("claim") in CLAIMS, f"{where}.claim", f"must be one of {', '.join(CLAIMS)}",
                 entry.get("claim"))
        names = entry.get("names")
        _require(isinstance(names, list), f"{where}.names", "must be a list", None)
        box_raw = entry.get("box")
        _require(isinstance(box_raw, list) and len(box_raw) == len(names), f"{where}.box",
                 "must be one [lo, hi] pair per variable", None)
        box = {n: (_q(b[0], f"{where}.box"), _q(b[1], f"{where}.box")) for n, b in zip(names, box_raw, strict=True)}
        try:
            problem = build_problem(protocol, params, entry["claim"], str(entry.get("rule_key")),
                                    Interpretation(entry.get("interpretation") or {}), entry.get("leader"), box)
        except (ProvesafeError, KeyError, ValueError) as exc:
            raise InvalidCertificate(f"the problem cannot be rebuilt ({exc})", field=where, hint=HINT) from None
        out.problems += 1
        if list(problem.names) != names or [list(b) for b in problem.box] != [list(box[n]) for n in names]:
            out.failures.append(f"{where}: variables or box differ from the rebuilt problem")
            continue
        edges_raw = entry.get("edges")
        _require(isinstance(edges_raw, list) and len(edges_raw) == len(names), f"{where}.edges",
                 "must be one list of edges per variable", None)
        edges = [[_q(x, f"{where}.edges") for x in e] for e in edges_raw]
        bad_edges = [d for d, e in enumerate(edges) if len(e) < 2 or e[0] != problem.box[d][0]
                     or e[-1] != problem.box[d][1] or any(a >= b for a, b in itertools.pairwise(e))]
        if bad_edges:
            out.failures.append(f"{where}: the grid edges of {[names[d] for d in bad_edges]} do not span the box")
            continue
        cells = _cells_of(entry, i, len(names))
        out.cells += len(cells)
        volume = {s: Fraction(0) for s in STATUSES}
        counts = {s: 0 for s in STATUSES}
        by_root: dict[tuple[int, ...], list[list[tuple[int, str, int]]]] = {}
        for j, c in enumerate(cells):
            cw = f"{where}.cells[{j}]"
            try:
                bounds = _rebuild(entry, c, edges, cw)
            except _Bad as exc:
                out.failures.append(str(exc))
                continue
            by_root.setdefault(tuple(c["root"]), []).append([(s[0], s[1], s[2]) for s in c["splits"]])
            vol = Fraction(1)
            for lo, hi in bounds:
                vol *= hi - lo
            volume[c["status"]] += vol
            counts[c["status"]] += 1
            status = c["status"]
            if status == CERTIFIED:
                out.certified_checked += 1
                if not _certified_ok(problem, bounds):
                    out.failures.append(f"{cw}: certified, but the exact bound of some margin is not >= 0 on "
                                        f"{[[fstr(a), fstr(b)] for a, b in bounds]}")
            elif status == REFUTED:
                pt_raw, label = c.get("point"), c.get("margin")
                if not (isinstance(pt_raw, list) and len(pt_raw) == len(names) and label in problem.margins):
                    out.failures.append(f"{cw}: refuted without a counterexample point and margin")
                    continue
                pt = tuple(_q(x, f"{cw}.point") for x in pt_raw)
                if not all(lo <= x <= hi for x, (lo, hi) in zip(pt, bounds, strict=True)):
                    out.failures.append(f"{cw}: the counterexample point is outside the cell")
                elif replay(problem, pt, str(label)) is None:
                    out.failures.append(f"{cw}: the counterexample does not replay (exact margin >= 0 or a "
                                        f"constraint fails)")
        grid = 1
        for e in edges:
            grid *= len(e) - 1
        if len(by_root) != grid:
            out.failures.append(f"{where}: {grid - len(by_root)} root cells of the grid are not covered")
        for root, paths in by_root.items():
            try:
                _tiles(paths, f"{where} root {list(root)}")
            except _Bad as exc:
                out.failures.append(str(exc))
        total = sum(volume.values())
        summary = entry.get("summary") or {}
        if summary.get("counts") != counts:
            out.failures.append(f"{where}: the stated counts {summary.get('counts')} are not the counts {counts}")
        if total and summary.get("volume_fraction") != {k: fstr(v / total) for k, v in volume.items()}:
            out.failures.append(f"{where}: the stated volume fractions differ from the cells'")
    out.valid = not out.failures
    out.seconds = time.perf_counter() - t0
    return out


def check_file(path: str | Path) -> CheckResult:
    """Load and check a certificate file."""
    return check(load(path))

"""Certificates: the cells of every problem with exact bounds, written as JSON and re-checked.

``certificate(result)`` lists what the run covers (``scope``: claims, rule rows, readings, box overrides),
then per distinct problem the root-grid edges, every leaf cell (root index, the splits that lead to it, exact
``"p/q"`` bounds, status, the lower bound the engine found), the verdict and the summary.

``check(data)`` re-verifies it without the float code and without trusting the file for what it covers
(docs/formats.md#certificate says exactly what a VALID certificate guarantees):

1. the protocol is rebuilt from its id / recorded variant file and its definition hash must match; the params
   are rebuilt (and validated) from the file;
2. the *list of problems* is rebuilt from the protocol, the params and the readings the file names, for every
   claim and rule row the checker is asked for (all of them unless ``claims`` / ``rule_keys`` restrict it;
   ``certify --check --claim X`` must be said explicitly): each rebuilt problem must be in the file, exactly
   once, under the same obligations, and nothing else may be;
3. each problem's *box* is rebuilt from the params ([0, v_max] per speed, [0, 1] per action placement; or the
   ``box`` the caller passes): the file's box must be that box, the root grid must span it and the cells must
   tile it (a complete split tree over the root grid);
4. every cell is re-checked by its status: ``certified`` cells are re-bounded in exact rational interval
   arithmetic (``exact``: monotone corners, exact intervals, the exact pairing of clips, the case-split sign
   argument; bisected up to ``EXACT_SPLITS`` levels), or by the checker's own exact bound of the whole region
   the cell lies in (``regions``: the region is rebuilt from the problem, not read from the file) -- never the
   float code nor the engine's ``grid`` stage; ``vacuous`` cells must have
   a constraint that fails on the whole cell, proved the same way; ``refuted`` cells must carry a point inside
   the cell that replays exactly as a counterexample on the claim; ``unknown`` cells must not hide a
   counterexample at their recorded point, their corners or their centre (``screen``);
5. the verdict, the counts and the volume fractions stated per problem must be the ones the cells give.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

from ..errors import InvalidCertificate, ProvesafeError
from ..interpretations import Interpretation
from ..params import Params, fstr, params_from_mapping
from ..protocol import Protocol
from ..safeio import MAX_RATIONAL_DIGITS, load_json, rational_text
from ..verdict import EngineResult
from . import exact
from .cells import CERTIFIED, REFUTED, UNKNOWN, VACUOUS, Cell
from .margins import CLAIMS, RULE_KEYS, Problem, enumerate_problems
from .regions import RegionProver

FORMAT = "provesafe-certificate"
VERSION = 2
EXACT_SPLITS = 4
STATUSES = (CERTIFIED, REFUTED, UNKNOWN, VACUOUS)
HINT = "A certificate is written by `provesafe certify --out DIR` (DIR/<params>.certificate.json)."
MAX_CERTIFICATE_BYTES = 500_000_000
MAX_CELLS = 5_000_000
MAX_SPLITS = 64
FROM_FILE = object()
"""``check(..., interpretation=FROM_FILE)`` (the default): the readings the file names."""


def _q(text: Any, where: str) -> Fraction:
    parts = rational_text(text) if isinstance(text, str) else None
    if parts is None:
        raise InvalidCertificate(f"must be an exact rational as a string \"p/q\" (at most {MAX_RATIONAL_DIGITS} "
                                 "digits each)", field=where, value=_short(text), hint=HINT)
    return Fraction(*parts)


def _short(value: Any) -> Any:
    if isinstance(value, str) and len(value) > 60:
        return value[:57] + "..."
    if isinstance(value, (list, dict)):
        return f"<a JSON {'array' if isinstance(value, list) else 'object'}>"
    return value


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
            "verdict": o.verdict.value,
            "cells": [cell_record(c) for c in o.cells],
            "summary": {"counts": dict(o.counts), "volume_fraction": {k: fstr(v) for k, v in o.volume.items()}},
        })
    scope = result.meta.get("scope") or {"claims": list(CLAIMS), "rule_keys": list(RULE_KEYS),
                                         "interpretation": None, "box": None}
    return {"format": FORMAT, "version": VERSION,
            "protocol": {"id": result.protocol, "hash": result.protocol_hash, "origin": protocol_origin},
            "params": result.params, "scope": scope,
            "settings": {"cells": result.meta.get("cells"), "depth": result.meta.get("depth")},
            "problems": problems}


@dataclass
class CheckResult:
    """The outcome of re-checking a certificate.

    valid: every check passed (see the module docstring); scope: what was checked (protocol, params, claims,
    rule rows, readings, box); verdicts: per obligation, the verdict the re-checked cells give.
    """

    valid: bool
    problems: int = 0
    cells: int = 0
    certified_checked: int = 0
    vacuous_checked: int = 0
    refuted_replayed: int = 0
    unknown_screened: int = 0
    failures: list[str] = field(default_factory=list)
    seconds: float = 0.0
    scope: dict[str, Any] = field(default_factory=dict)
    verdicts: dict[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"valid": self.valid, "problems": self.problems, "cells": self.cells,
                "certified_checked": self.certified_checked, "vacuous_checked": self.vacuous_checked,
                "refuted_replayed": self.refuted_replayed, "unknown_screened": self.unknown_screened,
                "failures": self.failures[:50], "seconds": self.seconds, "scope": self.scope,
                "verdicts": self.verdicts}


def load(path: str | Path) -> dict[str, Any]:
    """Read a certificate file (InvalidCertificate when it is not JSON of the right format)."""
    src = str(path)
    try:
        return _load(path, src)
    except InvalidCertificate as exc:
        exc.source = exc.source or src
        raise


def _load(path: str | Path, src: str) -> dict[str, Any]:
    data = load_json(path, lambda msg: InvalidCertificate(msg, source=src, hint=HINT),
                     max_bytes=MAX_CERTIFICATE_BYTES)
    _require(isinstance(data, dict), "(top level)", "must be a JSON object", None)
    _require(data.get("format") == FORMAT, "format", f"must be {FORMAT!r}", _short(data.get("format")))
    if data.get("version") == 1:
        raise InvalidCertificate("was written by an older provesafe (format version 1, without the scope of the "
                                 "run); it cannot be checked against what it must cover", source=src,
                                 field="version", value=1, hint="Re-run `provesafe certify --out DIR` to write a "
                                 "version 2 certificate.")
    _require(data.get("version") == VERSION, "version", f"must be {VERSION}", _short(data.get("version")))
    for key, kind in (("protocol", dict), ("params", dict), ("problems", list), ("scope", dict)):
        _require(isinstance(data.get(key), kind), key, f"must be a JSON {'object' if kind is dict else 'array'}",
                 _short(data.get(key)))
    return data


def _require(ok: bool, where: str, message: str, value: Any) -> None:
    if not ok:
        raise InvalidCertificate(message, field=where, value=value, hint=HINT)


def _is_int(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _cells_of(entry: Mapping[str, Any], where: str, dims: int) -> list[dict[str, Any]]:
    """The cells of a problem entry, every field's type checked (InvalidCertificate naming it)."""
    cells = entry.get("cells")
    _require(isinstance(cells, list) and bool(cells), f"{where}.cells", "must be a non-empty list",
             _short(cells))
    assert isinstance(cells, list)
    _require(len(cells) <= MAX_CELLS, f"{where}.cells", f"has more than {MAX_CELLS} cells", len(cells))
    for j, c in enumerate(cells):
        cw = f"{where}.cells[{j}]"
        _require(isinstance(c, dict), cw, "must be an object", _short(c))
        _require(c.get("status") in STATUSES, f"{cw}.status", f"must be one of {', '.join(STATUSES)}",
                 _short(c.get("status")))
        root = c.get("root")
        _require(isinstance(root, list) and len(root) == dims and all(_is_int(x) for x in root), f"{cw}.root",
                 f"must be {dims} whole numbers", _short(root))
        splits = c.get("splits")
        _require(isinstance(splits, list) and len(splits) <= MAX_SPLITS, f"{cw}.splits",
                 f"must be a list of at most {MAX_SPLITS} splits", _short(splits))
        for k, s in enumerate(splits):
            _require(isinstance(s, list) and len(s) == 3 and _is_int(s[0]) and isinstance(s[1], str)
                     and _is_int(s[2]) and s[2] in (0, 1), f"{cw}.splits[{k}]",
                     "must be [dimension, \"p/q\", side 0|1]", _short(s))
        bounds = c.get("bounds")
        _require(isinstance(bounds, list) and len(bounds) == dims
                 and all(isinstance(b, list) and len(b) == 2 for b in bounds), f"{cw}.bounds",
                 f"must be {dims} [lo, hi] pairs", _short(bounds))
        point = c.get("point")
        _require(point is None or (isinstance(point, list) and len(point) == dims), f"{cw}.point",
                 f"must be null or {dims} exact numbers", _short(point))
        for k, x in enumerate(point or []):
            _q(x, f"{cw}.point[{k}]")
        _require(c.get("lower") is None or isinstance(c.get("lower"), str), f"{cw}.lower",
                 "must be null or an exact number", _short(c.get("lower")))
        if c.get("lower") is not None:
            _q(c["lower"], f"{cw}.lower")
        _require(isinstance(c.get("method", ""), str), f"{cw}.method", "must be text", _short(c.get("method")))
        _require(c.get("margin") is None or isinstance(c.get("margin"), str), f"{cw}.margin",
                 "must be null or the label of a margin", _short(c.get("margin")))
    return cells


def _rebuild(cell: Mapping[str, Any], edges: Sequence[Sequence[Fraction]],
             where: str) -> tuple[tuple[Fraction, Fraction], ...]:
    bounds = []
    for d, k in enumerate(cell["root"]):
        if not 0 <= k < len(edges[d]) - 1:
            raise _Bad(f"{where}: root index {k} is outside the grid")
        bounds.append((edges[d][k], edges[d][k + 1]))
    for i, s in enumerate(cell["splits"]):
        d, t, side = s[0], _q(s[1], f"{where}.splits[{i}]"), s[2]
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
        raise _Bad(f"{where}: a cell and a sub-cell of it are both listed (or a cell is listed twice)")
    first = {(p[0][0], p[0][1]) for p in paths}
    if len(first) != 1:
        raise _Bad(f"{where}: sibling cells disagree on the split")
    for side in (0, 1):
        sub = [p[1:] for p in paths if p[0][2] == side]
        if not sub:
            raise _Bad(f"{where}: the {'lower' if side == 0 else 'upper'} half of a split is missing")
        _tiles(sub, where)


Box = tuple[tuple[Fraction, Fraction], ...]


def _halves(cell: Box) -> tuple[Box, Box]:
    d = max(range(len(cell)), key=lambda i: cell[i][1] - cell[i][0])
    lo, hi = cell[d]
    mid = (lo + hi) / 2
    return (tuple((lo, mid) if i == d else b for i, b in enumerate(cell)),
            tuple((mid, hi) if i == d else b for i, b in enumerate(cell)))


def _certified_ok(problem: Problem, cell: Box, splits: int = EXACT_SPLITS,
                  regions: RegionProver | None = None) -> bool:
    """Every margin >= 0 on *cell*: by the checker's own exact bound of the whole region containing the cell
    (``regions``, rebuilt from the problem, never read from the file), else re-bounded cell by cell."""
    if regions is not None and regions.proves(cell) is not None:
        return True
    return all(_margin_ok(m, problem.names, cell, splits) for m in problem.margins.values())


def _margin_ok(m: Any, names: Sequence[str], cell: Box, splits: int) -> bool:
    try:
        piece = exact.exact_case(m, names, cell)
        if exact.lower_bound(piece, names, cell).lo >= 0 or exact.split_certifies(piece, names, cell):
            return True
    except exact.ExactUnsupported:
        return False
    if splits <= 0:
        return False
    left, right = _halves(cell)
    return _margin_ok(m, names, left, splits - 1) and _margin_ok(m, names, right, splits - 1)


def _vacuous_ok(problem: Problem, cell: Box, splits: int = EXACT_SPLITS) -> bool:
    """Some constraint ``c >= 0`` fails at every point of the cell (exact: the lower bound of -c is > 0); a
    cell no single constraint empties is bisected (each half may be emptied by another constraint)."""
    names = problem.names
    for c in problem.constraints:
        try:
            piece = exact.exact_case(-c, names, cell)
            if exact.lower_bound(piece, names, cell).lo > 0:
                return True
        except exact.ExactUnsupported:
            continue
    if splits <= 0:
        return False
    left, right = _halves(cell)
    return _vacuous_ok(problem, left, splits - 1) and _vacuous_ok(problem, right, splits - 1)


# -- what the checker is asked to check ----------------------------------------------------------------------
@dataclass
class _Expected:
    protocol: Protocol
    params: Params
    claims: list[str]
    rule_keys: list[str]
    interpretation: Interpretation | None
    box: dict[str, tuple[Fraction, Fraction]] | None


def _interp_of(value: Any, where: str) -> Interpretation | None:
    if value is None:
        return None
    _require(isinstance(value, dict) and all(isinstance(k, str) and isinstance(v, str) for k, v in value.items()),
             where, "must be null (every reading) or an object ambiguity -> reading", _short(value))
    try:
        return Interpretation(dict(value))
    except ProvesafeError as exc:
        raise InvalidCertificate(exc.message, field=where, value=exc.value, hint=exc.hint) from None


def _box_of(value: Any, where: str) -> dict[str, tuple[Fraction, Fraction]] | None:
    if value is None:
        return None
    _require(isinstance(value, dict) and all(isinstance(v, list) and len(v) == 2 for v in value.values()), where,
             "must be null or an object variable -> [lo, hi]", _short(value))
    return {str(k): (_q(v[0], f"{where}.{k}"), _q(v[1], f"{where}.{k}")) for k, v in value.items()}


def _names(value: Any, where: str, valid: Sequence[str]) -> list[str]:
    _require(isinstance(value, list) and all(isinstance(x, str) and x in valid for x in value), where,
             f"must be a list among {', '.join(valid)}", _short(value))
    return sorted(set(value))


def _expected(data: Mapping[str, Any], claims: Sequence[str] | None, rule_keys: Sequence[str] | None,
              interpretation: Any, box: Mapping[str, tuple[Fraction, Fraction]] | None,
              params: Params | None, protocol: Protocol | None, out: CheckResult) -> _Expected:
    from ..catalog import get_protocol

    info = data["protocol"]
    for key in ("id", "hash"):
        _require(isinstance(info.get(key), str), f"protocol.{key}", "must be text", _short(info.get(key)))
    origin = info.get("origin")
    _require(origin is None or isinstance(origin, str), "protocol.origin", "must be null or text", _short(origin))
    if protocol is None:
        try:
            protocol = get_protocol(origin or info["id"])
        except ProvesafeError as exc:
            raise InvalidCertificate(f"the protocol cannot be rebuilt: {exc.message}", field="protocol",
                                     value=origin or info["id"], hint="Pass the variant file with --variant "
                                     "FILE.") from None
    if protocol.hash() != info["hash"]:
        out.failures.append(f"protocol {protocol.id}: its definition hash {protocol.hash()} differs from the "
                            f"certificate's {info['hash']} (the protocol changed, or the file was edited)")
    try:
        file_params = params_from_mapping(data["params"], source=None)
    except ProvesafeError as exc:
        raise InvalidCertificate(f"the parameters cannot be rebuilt: {exc.message}",
                                 field=f"params.{exc.field}" if exc.field else "params", value=exc.value,
                                 hint=HINT) from None
    from ..domain import check_domain

    try:
        check_domain(protocol, file_params)
    except ProvesafeError as exc:
        raise InvalidCertificate(f"the protocol cannot be evaluated with these params: {exc.paragraph()}",
                                 field="protocol", hint=HINT) from None
    if params is not None and _values(params) != _values(file_params):
        out.failures.append(f"the certificate is for other parameter values than {params.name!r}: "
                            f"{_values(file_params)}")
    scope = data["scope"]
    file_claims = _names(scope.get("claims"), "scope.claims", CLAIMS)
    file_rules = _names(scope.get("rule_keys"), "scope.rule_keys", RULE_KEYS)
    file_interp = _interp_of(scope.get("interpretation"), "scope.interpretation")
    file_box = _box_of(scope.get("box"), "scope.box")
    want_claims = sorted(set(claims or CLAIMS))
    want_rules = sorted(set(rule_keys or RULE_KEYS))
    if file_claims != want_claims:
        out.failures.append(f"the certificate covers the claims {file_claims}, not {want_claims}"
                            + ("" if claims else f" (to check a restricted run, say so: --claim "
                               f"{' --claim '.join(file_claims)})"))
    if file_rules != want_rules:
        out.failures.append(f"the certificate covers the rule rows {file_rules}, not {want_rules}"
                            + ("" if rule_keys else f" (to check a restricted run, say so: --rule "
                               f"{' --rule '.join(file_rules)})"))
    interp = file_interp if interpretation is FROM_FILE else interpretation
    if interpretation is not FROM_FILE and _interp_key(interpretation) != _interp_key(file_interp):
        out.failures.append(f"the certificate covers the readings {_reading_text(file_interp)}, not "
                            f"{_reading_text(interpretation)}")
    want_box = dict(box) if box else None
    if (file_box or None) != want_box:
        out.failures.append(f"the certificate covers the box {_box_text(file_box)}, not "
                            f"{_box_text(want_box)}: a certificate must cover the whole admissible domain")
    return _Expected(protocol, file_params, want_claims, want_rules, interp, want_box)


def _values(p: Params) -> dict[str, Any]:
    d = p.to_dict()
    d.pop("name", None)
    return d


def _interp_key(i: Any) -> Any:
    return None if i is None else tuple(sorted(i.to_dict().items()))


def _reading_text(i: Interpretation | None) -> str:
    return "every reading of every ambiguity" if i is None else f"'{i.label()}'"


def _box_text(b: Mapping[str, tuple[Fraction, Fraction]] | None) -> str:
    if not b:
        return "of the whole domain (speeds in [0, v_max], actions in their admissible ranges)"
    return ", ".join(f"{n} in [{fstr(lo)}, {fstr(hi)}]" for n, (lo, hi) in sorted(b.items()))


_REBUILT: dict[tuple[Any, ...], list[Problem]] = {}


def _rebuilt_problems(exp: _Expected) -> list[Problem]:
    """``enumerate_problems`` for what the checker expects, memoised in this process by everything that
    determines the problems (the protocol's definition hash, the params values, readings, claims, rules, box)."""
    key = (exp.protocol.hash(), repr(sorted(_values(exp.params).items())), _interp_key(exp.interpretation),
           tuple(exp.claims), tuple(exp.rule_keys), None if exp.box is None else tuple(sorted(exp.box.items())))
    if key not in _REBUILT:
        if len(_REBUILT) >= 8:
            _REBUILT.pop(next(iter(_REBUILT)))
        _REBUILT[key] = enumerate_problems(exp.protocol, exp.params, exp.interpretation, claims=exp.claims,
                                           rule_keys=exp.rule_keys, box=exp.box)
    return _REBUILT[key]


def _identity(claim: Any, rule_key: Any, leader: Any, interp: Any) -> tuple[Any, ...]:
    def text(x: Any) -> Any:
        return x if x is None or isinstance(x, str) else repr(x)

    key = (tuple(sorted((str(k), text(v)) for k, v in interp.items())) if isinstance(interp, dict)
           else repr(interp))
    return (text(claim), text(rule_key), text(leader), key)


def check(data: Mapping[str, Any], *, claims: Sequence[str] | None = None, rule_keys: Sequence[str] | None = None,
          interpretation: Any = FROM_FILE, box: Mapping[str, tuple[Fraction, Fraction]] | None = None,
          params: Params | None = None, protocol: Protocol | None = None) -> CheckResult:
    """Re-verify a loaded certificate (see the module docstring).

    claims / rule_keys: what the certificate must cover (default: every claim and rule row); interpretation:
    the readings it must cover (default: the ones the file names; ``None``: every reading); box: a box override
    it must have been computed with (default: none, the whole domain); params / protocol: what it must be for
    (default: the ones the file names, rebuilt and validated).
    """
    t0 = time.perf_counter()
    out = CheckResult(valid=True)
    exp = _expected(data, claims, rule_keys, interpretation, box, params, protocol, out)
    out.scope = {"protocol": {"id": exp.protocol.id, "hash": exp.protocol.hash()}, "params": exp.params.to_dict(),
                 "claims": exp.claims, "rule_keys": exp.rule_keys,
                 "interpretation": None if exp.interpretation is None else exp.interpretation.to_dict(),
                 "box": None if exp.box is None else {n: [fstr(a), fstr(b)] for n, (a, b) in exp.box.items()}}
    if out.failures and any(f.startswith("the certificate covers") for f in out.failures):
        out.valid = False  # it does not cover what it must: nothing more to re-check
        out.seconds = time.perf_counter() - t0
        return out
    try:
        problems = _rebuilt_problems(exp)
    except (ProvesafeError, ValueError, KeyError) as exc:
        raise InvalidCertificate(f"the problems cannot be rebuilt ({exc})", field="scope", hint=HINT) from None
    expected: dict[str, tuple[Problem, list[str]]] = {}
    for p in problems:
        fp = p.fingerprint()
        _first, ids = expected.setdefault(fp, (p, []))
        ids.append(f"{p.id}[{p.interpretation.label()}]")
    by_identity = {_identity(p.claim, p.rule_key, p.leader, p.interpretation.to_dict()): fp
                   for fp, (p, _) in expected.items()}
    seen: dict[str, int] = {}
    for i, entry in enumerate(data["problems"]):
        where = f"problems[{i}]"
        _require(isinstance(entry, dict), where, "must be an object", _short(entry))
        ident = _identity(entry.get("claim"), entry.get("rule_key"), entry.get("leader"), entry.get("interpretation"))
        found = by_identity.get(ident)
        if found is None:
            out.failures.append(f"{where} ({_short(entry.get('id'))}, reading {_short(entry.get('interpretation'))}) "
                                "is not a problem the protocol, params and scope define")
            continue
        if found in seen:
            out.failures.append(f"{where}: the problem {entry.get('id')} is listed twice (also "
                                f"problems[{seen[found]}])")
            continue
        seen[found] = i
        problem, ids = expected[found]
        out.problems += 1
        verdict = _check_problem(entry, where, problem, ids, out)
        for oid in ids:
            out.verdicts[oid] = verdict
    for fp, (p, ids) in expected.items():
        if fp not in seen:
            out.failures.append(f"the problem {p.id} [{p.interpretation.label()}] (obligations {', '.join(ids)}) "
                                "is missing: the certificate does not cover it")
            for oid in ids:
                out.verdicts[oid] = "missing"
    out.valid = not out.failures
    out.seconds = time.perf_counter() - t0
    return out


def _check_problem(entry: Mapping[str, Any], where: str, problem: Problem, ids: list[str],
                   out: CheckResult) -> str:
    """Check one problem entry against the rebuilt problem; the verdict its cells give ('invalid' if they
    cannot be checked)."""
    names = entry.get("names")
    if names != list(problem.names):
        out.failures.append(f"{where}: the variables {_short(names)} are not the problem's {list(problem.names)}")
        return "invalid"
    obligations = entry.get("obligations")
    if not isinstance(obligations, list) or sorted(map(str, obligations)) != sorted(ids):
        out.failures.append(f"{where}: the obligations {_short(obligations)} are not the ones this problem decides "
                            f"({', '.join(ids)})")
    box_raw = entry.get("box")
    _require(isinstance(box_raw, list) and len(box_raw) == len(problem.names)
             and all(isinstance(b, list) and len(b) == 2 for b in box_raw), f"{where}.box",
             "must be one [lo, hi] pair per variable", _short(box_raw))
    assert isinstance(box_raw, list)
    stated_box = tuple((_q(b[0], f"{where}.box"), _q(b[1], f"{where}.box")) for b in box_raw)
    if stated_box != problem.box:
        out.failures.append(f"{where}: the box {[[fstr(a), fstr(b)] for a, b in stated_box]} is not the problem's "
                            f"box {[[fstr(a), fstr(b)] for a, b in problem.box]} (rebuilt from the params)")
        return "invalid"
    edges_raw = entry.get("edges")
    _require(isinstance(edges_raw, list) and len(edges_raw) == len(problem.names)
             and all(isinstance(e, list) and len(e) <= MAX_CELLS for e in edges_raw), f"{where}.edges",
             "must be one list of edges per variable", _short(edges_raw))
    assert isinstance(edges_raw, list)
    edges = [[_q(x, f"{where}.edges[{d}]") for x in e] for d, e in enumerate(edges_raw)]
    bad_edges = [d for d, e in enumerate(edges) if len(e) < 2 or e[0] != problem.box[d][0]
                 or e[-1] != problem.box[d][1] or any(a >= b for a, b in itertools.pairwise(e))]
    if bad_edges:
        out.failures.append(f"{where}: the grid edges of {[problem.names[d] for d in bad_edges]} do not span the box")
        return "invalid"
    cells = _cells_of(entry, where, len(problem.names))
    out.cells += len(cells)
    volume = {s: Fraction(0) for s in STATUSES}
    counts = {s: 0 for s in STATUSES}
    by_root: dict[tuple[int, ...], list[list[tuple[int, str, int]]]] = {}
    failed_before = len(out.failures)
    unknown: list[tuple[str, Box]] = []
    prover = RegionProver(problem)
    for j, c in enumerate(cells):
        cw = f"{where}.cells[{j}]"
        try:
            bounds = _rebuild(c, edges, cw)
        except _Bad as exc:
            out.failures.append(str(exc))
            continue
        by_root.setdefault(tuple(c["root"]), []).append([(s[0], s[1], s[2]) for s in c["splits"]])
        vol = Fraction(1)
        for lo, hi in bounds:
            vol *= hi - lo
        status = c["status"]
        volume[status] += vol
        counts[status] += 1
        if c.get("margin") is not None and c["margin"] not in problem.margins:
            out.failures.append(f"{cw}: the margin label {_short(c['margin'])} is not a margin of the problem")
        recorded = _recorded_counterexample(problem, c, bounds, cw)
        if status == CERTIFIED:
            out.certified_checked += 1
            if not _certified_ok(problem, bounds, regions=prover):
                out.failures.append(f"{cw}: certified, but the exact bound of some margin is not >= 0 on "
                                    f"{[[fstr(a), fstr(b)] for a, b in bounds]}")
        elif status == VACUOUS:
            out.vacuous_checked += 1
            if not _vacuous_ok(problem, bounds):
                out.failures.append(f"{cw}: vacuous, but no constraint is shown to fail on the whole cell "
                                    f"{[[fstr(a), fstr(b)] for a, b in bounds]} (exact bounds)")
        elif status == REFUTED:
            out.refuted_replayed += 1
            if recorded is not True:
                out.failures.append(f"{cw}: refuted, but {recorded or 'it carries no counterexample point'}")
        else:
            if recorded is True:
                out.failures.append(f"{cw}: stated unknown, but its recorded point is an exact counterexample "
                                    "(the cell is refuted)")
            unknown.append((cw, bounds))
    if unknown:
        from .screen import CHECK_ADMISSIBLE, CHECK_BELOW, hidden_counterexamples

        out.unknown_screened += len(unknown)
        hidden = hidden_counterexamples(problem, [b for _, b in unknown], below=CHECK_BELOW,
                                        admissible=CHECK_ADMISSIBLE)
        for k, rec in sorted(hidden.items()):
            pt = ", ".join(f"{n}={fstr(x)}" for n, x in zip(problem.names, rec["point"], strict=True))
            out.failures.append(f"{unknown[k][0]}: stated unknown, but the exact replay at {pt} is a counterexample "
                                f"({rec['margin']} margin {rec['value']} m): the cell is refuted")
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
    summary_raw = entry.get("summary")
    summary: dict[str, Any] = summary_raw if isinstance(summary_raw, dict) else {}
    if summary.get("counts") != counts:
        out.failures.append(f"{where}: the stated counts {_short(summary.get('counts'))} are not the counts {counts}")
    if total and summary.get("volume_fraction") != {k: fstr(v / total) for k, v in volume.items()}:
        out.failures.append(f"{where}: the stated volume fractions differ from the cells'")
    if len(out.failures) > failed_before:
        return "invalid"
    if counts[REFUTED]:
        verdict = "refuted"
    elif counts[UNKNOWN] == 0 and counts[CERTIFIED] + counts[VACUOUS]:
        verdict = "certified"
    else:
        verdict = "unknown"
    if entry.get("verdict") != verdict:
        out.failures.append(f"{where}: the stated verdict {_short(entry.get('verdict'))} is not the verdict the cells "
                            f"give ({verdict})")
        return "invalid"
    return verdict


def _recorded_counterexample(problem: Problem, cell: Mapping[str, Any], bounds: Box, where: str) -> bool | str:
    """True when the cell's recorded point and margin replay exactly as a counterexample inside the cell; else
    why not (a message)."""
    from .replay import replay

    pt_raw, label = cell.get("point"), cell.get("margin")
    if pt_raw is None:
        return "it carries no counterexample point"
    if label not in problem.margins:
        return f"its margin label {_short(label)} is not a margin of the problem"
    pt = tuple(_q(x, f"{where}.point") for x in pt_raw)
    if not all(lo <= x <= hi for x, (lo, hi) in zip(pt, bounds, strict=True)):
        return "the counterexample point is outside the cell"
    if replay(problem, pt, str(label)) is None:
        return "the counterexample does not replay (exact margin >= 0 or a constraint fails)"
    return True


def check_file(path: str | Path, **kw: Any) -> CheckResult:
    """Load and check a certificate file (keywords: as ``check``)."""
    try:
        return check(load(path), **kw)
    except InvalidCertificate as exc:
        exc.source = exc.source or str(path)
        raise

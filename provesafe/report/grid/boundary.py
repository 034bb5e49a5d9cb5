"""The exact boundaries of ``prove --symbolic`` (``proofs/<protocol>/symbolic/results.json``) in a grid's plane.

A symbolic verdict of outcome ``condition`` (or ``partial``) partitions the parameter space into cells, each a
conjunction of ``expr >= 0`` (``> 0`` when strict) with a status (proved / refuted / unknown); docs/symbolic.md.
The file is read as data: each condition text goes through the whitelist parser (``provesafe.expr``), never eval
or sympify. With the parameters the grid holds fixed substituted exactly, a cell is a region of the plotted plane
(e.g. d_min x h); ``status_field`` evaluates the cells on a mesh for the drawing only, and ``exact_status`` decides
at a set's values exactly (rationals), which the index compares with that set's own per-set verdict.

The symbolic run has one ``a_max`` / ``v_max`` symbol (a claim's class); it is bound here only when IVs and HVs
have the same value, otherwise a cell using it is not drawn.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import sympy as sp

from ...params import Params

STATUS_CODE = {"proved": 1.0, "refuted": -1.0, "unknown": 0.0}

#: grid key (``Params.to_dict``, dotted) -> symbol of the symbolic run
AXIS_SYMBOL = {"h": "h", "d_min": "d_min", "iv.a_min": "a_i", "hv.a_min": "a_h", "lane_width": "W"}


@dataclass
class Cell:
    status: str
    conditions: list[tuple[sp.Expr, bool]]
    text: str
    horizon: str = "N >= 1"
    d_min_zero: bool = False


@dataclass
class Partition:
    """One symbolic verdict (obligation, reading) as cells."""

    id: str
    interpretation: dict[str, str]
    outcome: str
    statement: str
    cells: list[Cell] = field(default_factory=list)

    def symbols(self) -> set[str]:
        return {s.name for c in self.cells for e, _ in c.conditions for s in e.free_symbols}  # type: ignore


def results_path(protocol_id: str) -> Path:
    return Path("proofs") / protocol_id / "symbolic" / "results.json"


def load_partitions(protocol: Any) -> tuple[dict[tuple[str, str], Any], str]:
    """The symbolic verdicts of *protocol* by (obligation id, reading key), and a note when there are none."""
    from ...errors import UsageError
    from ...safeio import load_json

    path = results_path(protocol.id)
    if not path.is_file():
        return {}, f"no symbolic verdicts ({path.as_posix()} does not exist; `provesafe prove --symbolic " \
                   "--write-proofs` writes it)"
    try:
        doc = load_json(path, lambda m: UsageError(m), max_bytes=100_000_000)
    except UsageError as exc:
        return {}, f"the symbolic verdicts {path.as_posix()} cannot be read ({exc.message})"
    if not isinstance(doc, dict) or doc.get("protocol_hash") != protocol.hash():
        return {}, f"the symbolic verdicts {path.as_posix()} are of another definition of protocol {protocol.id} " \
                   "(hash differs), so no boundary is drawn"
    out: dict[tuple[str, str], Any] = {}
    try:
        for o in doc.get("obligations") or []:
            if o["outcome"] in ("condition", "partial"):
                out[(str(o["id"]), reading_key(dict(o.get("interpretation") or {})))] = o
    except (KeyError, TypeError, AttributeError, ValueError) as exc:
        return {}, f"the symbolic verdicts {path.as_posix()} are malformed ({exc.__class__.__name__})"
    return Partitions(out, path.as_posix()), ""


class Partitions(dict):  # type: ignore[type-arg]
    """The symbolic verdicts by (obligation id, reading key); each parsed into a ``Partition`` when first asked
    for (the file holds hundreds; a grid needs a few)."""

    def __init__(self, raw: dict[tuple[str, str], Any], source: str) -> None:
        super().__init__(raw)
        self.source = source

    def get(self, key: Any, default: Any = None) -> Any:
        raw = super().get(key)
        if raw is None:
            return default
        if not isinstance(raw, Partition):
            raw = self._parse(raw)
            self[key] = raw
        return raw

    def _parse(self, o: dict[str, Any]) -> Partition | None:
        from ...errors import ProvesafeError
        from ...expr import parse_expression
        from ...prove.parametric.certificate import symbols

        names = symbols()
        try:
            part = Partition(str(o["id"]), dict(o.get("interpretation") or {}), str(o["outcome"]),
                             str(o.get("statement", "")))
            for c in o.get("cells") or []:
                conds = [(parse_expression(str(text), field="cell condition", source=self.source, allowed=names),
                          bool(strict)) for text, strict in c["exprs"]]
                part.cells.append(Cell(str(c["status"]), conds, "; ".join(map(str, c.get("conditions") or [])),
                                       str(c.get("horizon", "N >= 1")), bool(c.get("d_min_zero"))))
        except (KeyError, TypeError, ValueError, ProvesafeError):  # a malformed entry: no boundary for it
            return None
        return part


def reading_key(interp: dict[str, str]) -> str:
    """A reading as text with options at their default left out (a per-set row may name an ambiguity the
    symbolic run does not split on, at its default)."""
    from ...interpretations import AMBIGUITIES

    return json.dumps({k: v for k, v in interp.items() if k not in AMBIGUITIES or AMBIGUITIES[k].default != v},
                      sort_keys=True)


def fixed_values(params: Params, plotted: set[str]) -> dict[str, Fraction]:
    """The symbolic run's parameter values at *params*, the plotted symbols left out; ``a_max`` / ``v_max`` only
    when IVs and HVs agree (else left out: cells using them are not drawn)."""
    vals: dict[str, Fraction] = {"h": params.h, "d_min": params.d_min, "a_i": params.a_i, "a_h": params.a_h,
                                 "W": params.lane_width}
    if params.iv.a_max == params.hv.a_max:
        vals["a_max"] = params.iv.a_max
    if params.iv.v_max == params.hv.v_max:
        vals["v_max"] = params.iv.v_max
    return {k: v for k, v in vals.items() if k not in plotted}


def _cell_applies(cell: Cell, horizon: int, d_min: Fraction | None) -> bool:
    if cell.horizon == "N = 1" and horizon != 1:
        return False
    if cell.horizon == "N >= 2" and horizon < 2:
        return False
    return not (cell.d_min_zero and d_min is not None and d_min != 0)


def substituted(part: Partition, fixed: dict[str, Fraction]) -> list[tuple[Cell, list[tuple[sp.Expr, bool]]]]:
    from ...vocabulary import SYM

    subs = {SYM[k]: sp.Rational(v.numerator, v.denominator) for k, v in fixed.items()}
    return [(c, [(sp.expand(e.xreplace(subs)), s) for e, s in c.conditions]) for c in part.cells]


def exact_status(part: Partition, params: Params) -> str | None:
    """The status of the cell holding *params* (exact), None if no cell holds it or a symbol is unbound."""
    fixed = fixed_values(params, set())
    for cell, conds in substituted(part, fixed):
        if not _cell_applies(cell, params.horizon, params.d_min):
            continue
        inside = True
        for e, strict in conds:
            if e.free_symbols:
                return None
            if not (e > 0 if strict else e >= 0):
                inside = False
                break
        if inside:
            return cell.status
    return None


def status_field(part: Partition, params: Params, xs: Any, ys: Any, x_sym: str, y_sym: str | None) -> Any:
    """Cell status codes (``STATUS_CODE``; NaN: no cell) on the mesh *xs* x *ys* (floats: for the drawing only),
    the other parameters at *params*; None if a cell condition keeps a symbol that is neither plotted nor
    bound."""
    import numpy as np

    from ...compile import numpy_function

    plotted = {x_sym} | ({y_sym} if y_sym else set())
    fixed = fixed_values(params, plotted)
    names = [x_sym] + ([y_sym] if y_sym else [])
    out = np.full(np.shape(xs), np.nan)
    d_min_var = None if "d_min" in plotted else params.d_min
    for cell, conds in substituted(part, fixed):
        if not _cell_applies(cell, params.horizon, d_min_var):
            continue
        inside = np.ones(np.shape(xs), dtype=bool)
        for e, strict in conds:
            if {s.name for s in e.free_symbols} - set(names):  # type: ignore[attr-defined]
                return None
            fn = numpy_function(e, names)
            val = np.asarray(fn(xs, ys) if y_sym else fn(xs), dtype=float)
            inside &= (val > 0) if strict else (val >= 0)
        if cell.d_min_zero and "d_min" in plotted:
            grid = xs if x_sym == "d_min" else ys
            inside &= grid == 0
        out = np.where(np.isnan(out) & inside, STATUS_CODE.get(cell.status, 0.0), out)
    return out

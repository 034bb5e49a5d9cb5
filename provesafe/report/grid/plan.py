"""The plan of a grid report: which sets, which folders, which parameters vary; checked before any work.

Folder layout (docs/formats.md#grid-report): ``OUT/grid.json`` (this plan, written first: it marks the folder
as a grid report), ``OUT/<protocol>-<set>/`` (one report folder per set), ``OUT/done/<set>.json`` (the record
of a finished set and its resume key), ``OUT/index.{json,md,html}`` and ``OUT/figures/`` (written last, only
when every set is finished).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ...errors import UsageError
from ...interpretations import Interpretation
from ...params import Params
from ...protocol import Protocol
from ..settings import Settings

SCHEMA = "provesafe.grid/1"
PLAN_SCHEMA = "provesafe.grid-plan/1"
MAX_SETS = 1000
"""At most this many sets per grid report: a full report costs minutes per set."""


@dataclass(frozen=True)
class Axis:
    """A parameter the grid varies: its key (``h``, ``d_min``, ``iv.a_min``, ...) and its values in set order
    (exact, as ``"p/q"`` text)."""

    key: str
    values: tuple[str, ...]


@dataclass
class GridPlan:
    """Everything a grid run needs, checked: the sets, their folders and resume keys, the varied axes."""

    protocol: Protocol
    sets: list[Params]
    out: Path
    set_dirs: list[Path]
    keys: list[str]
    axes: list[Axis]
    interpretation: Interpretation | None
    settings: Settings
    name: str

    def to_dict(self) -> dict[str, Any]:
        return {"schema": PLAN_SCHEMA, "name": self.name, "protocol": self.protocol.id,
                "protocol_hash": self.protocol.hash(),
                "sets": [{"name": p.name, "folder": d.name, "key": k}
                         for p, d, k in zip(self.sets, self.set_dirs, self.keys, strict=True)]}


def flat_values(params: Params) -> dict[str, str]:
    """The set's values by dotted key (``iv.a_min``), exact text; the name left out."""
    out: dict[str, str] = {}
    for k, v in params.to_dict().items():
        if k == "name":
            continue
        if isinstance(v, dict):
            out.update({f"{k}.{kk}": str(vv) for kk, vv in v.items()})
        else:
            out[k] = str(v)
    return out


def varied_axes(sets: list[Params]) -> list[Axis]:
    """The keys whose value differs between sets, in the order of ``Params.to_dict``."""
    flats = [flat_values(p) for p in sets]
    keys = list(flats[0]) if flats else []
    return [Axis(k, tuple(f.get(k, "") for f in flats)) for k in keys if len({f.get(k) for f in flats}) > 1]


def resume_key(protocol: Protocol, params: Params, interp: Interpretation | None, settings: Settings) -> str:
    """A hash of everything that determines a set's report: params values, protocol definition, readings, stages,
    budgets, seed, obligations, stored counterexamples folder and the provesafe version. ``--resume`` keeps a
    finished set only when its stored key is this one."""
    from ..._version import __version__

    doc = {"params": params.to_dict(), "protocol": protocol.hash(),
           "interpretation": None if interp is None else interp.to_dict(), "settings": settings.to_dict(),
           "provesafe": __version__}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:32]


def grid_name(sets: list[Params]) -> str:
    """The grid's name: the common stem of the set names ``<grid name>-<index>``."""
    first = sets[0].name
    return first.rsplit("-", 1)[0] if "-" in first else first


def is_grid_folder(out: Path) -> bool:
    """*out* holds a previous grid report (its ``grid.json`` plan)."""
    from ...safeio import load_json

    path = out / "grid.json"
    if not path.is_file():
        return False
    try:
        doc = load_json(path, lambda m: UsageError(m), max_bytes=50_000_000)
    except UsageError:
        return False
    return isinstance(doc, dict) and doc.get("schema") == PLAN_SCHEMA


def check_grid_out(out: Path, *, force: bool) -> None:
    """Refuse, before any work, a grid folder that is a file, or a non-empty folder that is not a previous grid
    report (unless ``force``: then the set folders and index files are written into it, nothing else is
    removed)."""
    from ...safeio import writable_dir

    if out.exists() and not out.is_dir():
        raise UsageError("is a file: a grid report is a folder, and provesafe never replaces a file of yours",
                         field="--out", value=str(out), hint="Give the path of a folder (new, empty, or a previous "
                         "grid report).")
    writable_dir(out.parent if str(out.parent) else Path("."), field="--out")
    if out.is_dir() and not force and any(out.iterdir()) and not is_grid_folder(out):
        raise UsageError("is a non-empty folder and not a previous grid report (no grid.json): the set reports "
                         "and the index would be written among what it holds", field="--out", value=str(out),
                         hint="Choose a new or empty folder, or pass --force to write into it.")


def make_plan(protocol: Protocol, sets: list[Params], *, out: Path | None, interpretation: Interpretation | None,
              settings: Settings, force: bool, grid: str | None, max_sets: int | None = None) -> GridPlan:
    """Check the grid (size, names, output folders) and build the plan; nothing is written."""
    from ...safeio import require_component
    from ..build import REPORT_KIND, check_out_dir

    max_sets = MAX_SETS if max_sets is None else max_sets
    if len(sets) > max_sets:
        axes = varied_axes(sets)
        sizes = " x ".join(f"{a.key} ({len(set(a.values))} values)" for a in axes)
        raise UsageError(f"has {len(sets)} parameter sets ({sizes}); a grid report takes at most {max_sets} (a full "
                         "report costs minutes per set)", field="--grid", value=grid,
                         hint="Use fewer values per key, or certify the grid (provesafe certify --grid).")
    require_component(protocol.id, what="the protocol id", field="--variant")
    names = [p.name for p in sets]
    if len(set(names)) != len(names):
        raise UsageError("two parameter sets have the same name; their report folders would overwrite each other",
                         field="--grid", value=grid)
    name = grid_name(sets)
    root = out if out is not None else Path("reports") / f"{protocol.id}-{name}"
    check_grid_out(root, force=force)
    dirs = []
    for p in sets:
        require_component(p.name, what="the params name", field="--grid")
        d = root / f"{protocol.id}-{p.name}"
        check_out_dir(d, REPORT_KIND, force=force, field=f"--out (the folder of set {p.name!r})")
        dirs.append(d)
    keys = [resume_key(protocol, p, interpretation, settings) for p in sets]
    return GridPlan(protocol, list(sets), root, dirs, keys, varied_axes(sets), interpretation, settings, name)

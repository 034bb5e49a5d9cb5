"""The index of a grid report (``index.json`` schema ``provesafe.grid/1``, ``index.md``, ``index.html``).

One row per set: the varied parameter values, per obligation group of ``verdicts.GROUPS`` the verdict counts and
a status, per physical property (``properties.PROPERTIES``) a status. Built from the set folders' ``verdicts.json``
only, so it is the same whichever way the sets ran; it holds no times (those are in ``timings.json``).

Status of a group or a property on a set, over its rows (every reading checked):
``refuted`` if a row is refuted, else ``holds`` if every row is proved or certified, else ``unknown``;
``not checked`` when the set has no row of it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ...errors import UsageError
from ...verdict import write_atomic, write_json_atomic
from ..properties import HELD, PROPERTIES, TITLES
from ..verdicts import GROUPS
from .plan import SCHEMA, GridPlan

OTHER = ("other", "Other claims")
STATUSES = ("holds", "refuted", "unknown", "not checked")


def group_key(row_id: str) -> str:
    """The ``verdicts.GROUPS`` prefix a row id belongs to (``other`` for none)."""
    for prefix, _ in GROUPS:
        if row_id.startswith(prefix):
            return prefix
    return OTHER[0]


def status_of(verdicts: list[str]) -> str:
    if not verdicts:
        return "not checked"
    if "refuted" in verdicts:
        return "refuted"
    if all(v in HELD for v in verdicts):
        return "holds"
    return "unknown"


def _counts(verdicts: list[str]) -> dict[str, int]:
    out: dict[str, int] = {}
    for v in verdicts:
        out[v] = out.get(v, 0) + 1
    return dict(sorted(out.items()))


def read_verdicts(folder: Path) -> dict[str, Any]:
    from ...safeio import load_json
    from ..verdicts import SCHEMA as VERDICTS

    doc = load_json(folder / "verdicts.json", lambda m: UsageError(m, field="--grid", value=str(folder)),
                    max_bytes=200_000_000)
    if not isinstance(doc, dict) or doc.get("schema") != VERDICTS or not isinstance(doc.get("verdicts"), list):
        raise UsageError("is not a verdicts file of this provesafe", field="--grid", value=str(folder))
    return doc


def set_row(plan: GridPlan, i: int, doc: dict[str, Any]) -> dict[str, Any]:
    """The index row of set *i* from its ``verdicts.json``."""
    from ..properties import property_of

    by_group: dict[str, list[str]] = {}
    by_prop: dict[str, list[str]] = {}
    for r in doc["verdicts"]:
        rid, verdict = str(r.get("id")), str(r.get("verdict"))
        by_group.setdefault(group_key(rid), []).append(verdict)
        prop = property_of(rid)
        if prop:
            by_prop.setdefault(prop[0], []).append(verdict)
    params = plan.sets[i]
    return {
        "name": params.name,
        "folder": plan.set_dirs[i].name,
        "values": {a.key: a.values[i] for a in plan.axes},
        "counts": doc.get("counts", {}),
        "groups": {k: {"status": status_of(v), "counts": _counts(v)} for k, v in sorted(by_group.items())},
        "properties": {p: status_of(by_prop.get(p, [])) for p in PROPERTIES},
    }


def index_document(plan: GridPlan, rows: list[dict[str, Any]], maps: list[dict[str, Any]]) -> dict[str, Any]:
    used = {g for r in rows for g in r["groups"]}
    groups = [{"key": p, "title": t} for p, t in (*GROUPS, OTHER) if p in used]
    return {
        "schema": SCHEMA,
        "name": plan.name,
        "protocol": {"id": plan.protocol.id, "hash": plan.protocol.hash()},
        "settings": plan.settings.to_dict(),
        "interpretation": None if plan.interpretation is None else plan.interpretation.to_dict(),
        "axes": [{"key": a.key, "values": list(a.values)} for a in plan.axes],
        "groups": groups,
        "properties": [{"key": p, "title": TITLES[p]} for p in PROPERTIES],
        "sets": rows,
        "maps": maps,
    }


def write_index(plan: GridPlan, outcomes: list[Any]) -> dict[str, Any]:
    """Write the figures, ``index.json``, ``index.md``, ``index.html`` and ``timings.json`` (each atomically)."""
    from .figures import draw_maps
    from .render import render_html, render_markdown

    docs = [read_verdicts(d) for d in plan.set_dirs]
    rows = [set_row(plan, i, doc) for i, doc in enumerate(docs)]
    maps = draw_maps(plan, rows, docs, plan.out / "figures")
    doc = index_document(plan, rows, maps)
    write_json_atomic(plan.out / "timings.json",
                      {o.name: {"seconds": round(o.seconds, 3), "resumed": o.resumed} for o in outcomes})
    write_atomic(plan.out / "index.md", render_markdown(doc))
    write_atomic(plan.out / "index.html", render_html(doc, plan.out))
    write_json_atomic(plan.out / "index.json", doc)
    return doc

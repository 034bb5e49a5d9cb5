"""Rendering the grid index: Markdown and a self-contained HTML page (maps embedded), from ``index.json``'s
document (templates ``grid.md.j2`` / ``grid.html.j2``; the HTML one is autoescaped)."""

from __future__ import annotations

import base64
from pathlib import Path
from typing import Any

from ..render import _ENV

SHORT = {"holds": "holds", "refuted": "REFUTED", "unknown": "unknown", "not checked": "-"}


def _cell(g: dict[str, Any] | None) -> str:
    if not g:
        return "-"
    counts = ", ".join(f"{n} {k}" for k, n in g["counts"].items())
    return f"{SHORT[g['status']]} ({counts})"


def _context(doc: dict[str, Any], root: Path | None) -> dict[str, Any]:
    maps = []
    for m in doc["maps"]:
        data = ""
        if root is not None and m.get("figure") and (root / m["figure"]).is_file():
            data = base64.b64encode((root / m["figure"]).read_bytes()).decode()
        maps.append({**m, "data": data})
    return {"doc": doc, "maps": maps, "cell": _cell, "short": SHORT,
            "titles": {p["key"]: p["title"] for p in doc["properties"]}}


def render_markdown(doc: dict[str, Any]) -> str:
    return _ENV.get_template("grid.md.j2").render(**_context(doc, None))


def render_html(doc: dict[str, Any], root: Path) -> str:
    return _ENV.get_template("grid.html.j2").render(**_context(doc, root))

"""Rendering a report: Markdown and a self-contained HTML page (figures embedded) from one context."""

from __future__ import annotations

import base64
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import jinja2

from .verdicts import Row

_ENV = jinja2.Environment(
    loader=jinja2.PackageLoader("provesafe.report", "templates"),
    autoescape=jinja2.select_autoescape(["html", "html.j2"]),
    keep_trailing_newline=True,
    undefined=jinja2.StrictUndefined,
)


@dataclass
class Figure:
    """A figure file inside the report folder (``path`` relative to it)."""

    path: str
    caption: str


@dataclass
class Section:
    title: str
    text: str
    figures: list[Figure] = field(default_factory=list)


def _flatten(d: dict[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    out: list[tuple[str, Any]] = []
    for k, v in d.items():
        if isinstance(v, dict):
            out += _flatten(v, f"{prefix}{k}.")
        else:
            out.append((f"{prefix}{k}", v))
    return out


def context(*, root: Path, protocol: dict[str, Any], params: dict[str, Any], rows: list[Row],
            summary: list[str], counts: dict[str, int], sections: list[Section], versions: dict[str, str],
            settings: dict[str, Any], repairs: list[str], analysis: Any = None) -> dict[str, Any]:
    secs = []
    for s in sections:
        figs = []
        for f in s.figures:
            file = root / f.path
            data = base64.b64encode(file.read_bytes()).decode() if file.exists() else ""
            figs.append({"path": f.path, "caption": f.caption, "data": data})
        secs.append({"title": s.title, "text": s.text, "figures": figs})
    ordered = sorted(rows, key=Row.key)
    anchors: dict[int, str] = {}
    seen: set[str] = set()
    from .findings import anchor

    for r in ordered:  # the first row of each obligation carries its anchor
        a = anchor(r.id)
        if a not in seen:
            seen.add(a)
            anchors[id(r)] = a
    from .findings import TITLES, headline

    return {"protocol": protocol, "params": params, "rows": ordered, "summary": summary,
            "counts": counts, "sections": secs, "versions": versions, "settings": settings,
            "params_flat": _flatten(params), "repairs": repairs,
            "findings": analysis.findings if analysis else [], "titles": TITLES,
            "headline": headline(analysis.findings) if analysis else "",
            "root_causes": [(g, g.summary(analysis.params)) for g in analysis.root_causes] if analysis else [],
            "coverage": analysis.coverage if analysis else [],
            "row_anchor": lambda r: anchors.get(id(r), ""), "anchor": anchor, "known_anchors": seen,
            "md": _md_cell}


def _md_cell(text: str) -> str:
    """Text for a Markdown table cell (pipes escaped, one line)."""
    return " ".join(str(text).split()).replace("|", "\\|")


def render_markdown(ctx: dict[str, Any]) -> str:
    return _ENV.get_template("report.md.j2").render(**ctx)


def render_html(ctx: dict[str, Any]) -> str:
    return _ENV.get_template("index.html.j2").render(**ctx)

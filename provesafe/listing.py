"""``provesafe list``: protocols, interpretations, shipped params and variants, obligations, scenarios."""

from __future__ import annotations

import argparse
import importlib
from typing import Any

from .catalog import get_protocol
from .cliutil import emit
from .interpretations import AMBIGUITIES
from .params import DATA_DIR, load_params, shipped_params
from .protocols import BUILTIN, shipped_variants


def _optional(module: str, attr: str) -> Any:
    try:
        return getattr(importlib.import_module(module), attr)
    except (ModuleNotFoundError, AttributeError):
        return None


def collect() -> dict[str, Any]:
    """Everything `provesafe list` shows, as a JSON-ready dict."""
    protocols = [get_protocol(pid).summary() for pid in BUILTIN]
    variants = []
    for name in shipped_variants():
        proto = get_protocol(name)
        variants.append({"name": name, "extends": proto.extends, "description": proto.description,
                         "hash": proto.hash()})
    params = []
    for name in shipped_params():
        p = load_params(name)
        params.append({"name": name, "description": p.description, **p.to_dict()})
    grids = sorted(path.stem for path in (DATA_DIR / "grids").glob("*.toml"))
    obligations = _optional("provesafe.prove.obligations", "OBLIGATION_IDS")
    scenarios = _optional("provesafe.sim.scenarios", "SCENARIOS")
    return {
        "protocols": protocols,
        "interpretations": {a.id: {"passage": a.passage, "question": a.question, "default": a.default,
                                   "options": dict(a.options)} for a in AMBIGUITIES.values()},
        "params": params,
        "grids": grids,
        "variants": variants,
        "obligations": list(obligations) if obligations else [],
        "scenarios": sorted(scenarios) if scenarios else [],
    }


def render(data: dict[str, Any]) -> str:
    lines = ["Protocols:"]
    for p in data["protocols"]:
        lines.append(f"  {p['id']}  {p['title']}  (hash {p['hash']})")
        for name, d in p["distances"].items():
            lines.append(f"      {name}({', '.join(d['args'])}) = {d['expr']}    [{d['source']}]")
        lines.append("    rule table:")
        for key, r in p["rules"].items():
            lines.append(f"      {key:28s} {r['distance']} with {r['a']}    {r['source']}")
    lines.append("")
    lines.append("Interpretations (ambiguous passages; * = default reading):")
    for aid, a in data["interpretations"].items():
        lines.append(f"  {aid}: {a['question']}")
        for opt, meaning in a["options"].items():
            mark = "*" if opt == a["default"] else " "
            lines.append(f"     {mark} {opt}: {meaning}")
    lines.append("")
    lines.append("Params (shipped):")
    for p in data["params"]:
        lines.append(f"  {p['name']}: {p['description']}")
    lines.append("Grids (shipped): " + (", ".join(data["grids"]) or "none"))
    lines.append("Variants (shipped):")
    for v in data["variants"]:
        lines.append(f"  {v['name']} (extends {v['extends']}): {v['description']}")
    if data["obligations"]:
        lines.append("Obligations: " + ", ".join(data["obligations"]))
    if data["scenarios"]:
        lines.append("Scenarios: " + ", ".join(data["scenarios"]))
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    data = collect()
    emit(args.format, data, render(data))
    return 0


def register(sub: Any) -> None:
    p = sub.add_parser("list", help="protocols, interpretations, shipped params and variants, obligations, scenarios")
    p.add_argument("--format", choices=("text", "json"), default="text")
    p.set_defaults(func=run)

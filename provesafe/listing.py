"""``provesafe list``: protocols, interpretations, shipped params and variants, obligations, scenarios."""

from __future__ import annotations

import argparse
from typing import Any

from .catalog import get_protocol
from .cliutil import emit
from .interpretations import AMBIGUITIES
from .params import DATA_DIR, load_params, shipped_params
from .protocols import BUILTIN, shipped_variants


def obligations() -> list[dict[str, Any]]:
    """Every obligation of ``provesafe prove``: id, the claim, its source in the paper, the readings it may
    depend on; then the certify claims and the monitored properties of the hunter."""
    from .certify.margins import CLAIMS, RULE_KEYS, claim_dependencies
    from .prove.obligations import SPECS
    from .sim.api import PROPERTIES

    lmk, paper = get_protocol("lmk"), load_params("paper")
    simulated = [a.id for a in AMBIGUITIES.values() if {"simulate", "hunt"} & set(a.affects)]

    out = [{"id": s.id, "engine": "prove", "claim": s.claim, "source": s.source, "readings": list(s.deps)}
           for s in SPECS.values()]
    for claim in CLAIMS:
        out.append({"id": f"{claim}/<rule>", "engine": "certify", "claim": f"{claim} over the box of states, per "
                    f"rule row ({', '.join(RULE_KEYS)})", "source": "Theorems 1-2; MPC (5)",
                    "readings": list(claim_dependencies(lmk, paper, claim, RULE_KEYS[0]))})
    for prop in PROPERTIES:
        out.append({"id": f"hunt.{prop}", "engine": "hunt", "claim": f"no scenario violates '{prop}' (searched, "
                    "never proved)", "source": "Theorems 1-4", "readings": simulated})
    return out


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
    from .sim.scenarios import SCENARIOS
    return {
        "protocols": protocols,
        "interpretations": {a.id: {"passage": a.passage, "question": a.question, "default": a.default,
                                   "options": dict(a.options)} for a in AMBIGUITIES.values()},
        "params": params,
        "grids": grids,
        "variants": variants,
        "obligations": obligations(),
        "scenarios": sorted(SCENARIOS),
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
    lines.append("")
    lines.append("Obligations (id, engine, readings it may depend on; the claim; its source in the paper):")
    for o in data["obligations"]:
        readings = ", ".join(o["readings"]) or "none"
        lines.append(f"  {o['id']}  [{o['engine']}; readings: {readings}]")
        lines.append(f"      {o['claim']}")
        lines.append(f"      source: {o['source']}")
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

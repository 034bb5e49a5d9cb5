"""The package is layered: model and claims, the MPC layer, the engines side by side, report/audit, the CLI.

The import graph of ``provesafe/`` (every ``import`` statement, function-local ones included) has no cycle,
and every import goes to the module's own package or to a lower layer. ``docs/develop.md`` shows the layers.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2] / "provesafe"

# Layers, bottom first. A module imports only modules of its own package or of a lower layer. The engines
# prove, certify and sim are side by side (none imports another); hunt searches through the simulator.
LAYERS: list[tuple[str, tuple[str, ...]]] = [
    ("model", ("_version", "errors", "vocabulary", "ball", "parallel", "interpretations", "dims", "expr", "compile",
               "exacteval", "kinematics", "params", "verdict", "distances", "protocol", "protocols", "variant", "catalog",
               "claims", "setting", "safeio", "domain", "buildcache", "symfast")),
    ("mpc", ("mpc",)),
    ("engines", ("prove", "certify", "sim")),
    ("search", ("hunt",)),
    ("report", ("report",)),
    ("cli", ("cli", "cliutil", "listing", "__init__")),
]
CLI_MODULES = ("command", "pytest_plugin")
"""Modules of an engine package that belong to the command line (argument parsing, the pytest plugin)."""


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in ROOT.rglob("*.py")}


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:
                cand = f"{target}.{alias.name}"
                out.add(cand if cand in known else target)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return {t for t in out if t in known and t != name}


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    known = set(mods)
    return {m: _imports(m, p, known) for m, p in mods.items()}


def _layer(module: str) -> tuple[int, str]:
    parts = module.split(".")
    top = "__init__" if module == "provesafe" else parts[1]
    if parts[-1] in CLI_MODULES:
        return len(LAYERS) - 1, "cli"
    for rank, (name, members) in enumerate(LAYERS):
        if top in members:
            return rank, name
    raise AssertionError(f"module {module} is in no layer: add its package to LAYERS in {__file__}")


def _package(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def test_no_import_cycles() -> None:
    """No two modules of provesafe import each other, directly or through others (local imports count)."""
    graph = _graph()
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    cycles: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    assert [] == cycles


def test_imports_go_down_the_layers() -> None:
    """Every import goes to a lower layer or stays in its package (the model layer's modules may import each
    other, without cycles); the engines do not import each other."""
    bad = []
    for module, targets in sorted(_graph().items()):
        rank, layer = _layer(module)
        for t in sorted(targets):
            t_rank, t_layer = _layer(t)
            if t_rank < rank or (t_rank == rank and (layer in ("model", "cli") or _package(t) == _package(module))):
                continue
            if t_rank >= rank:
                bad.append(f"{module} ({layer}) imports {t} ({t_layer})")
    assert [] == bad


def test_the_layer_test_sees_a_violation() -> None:
    """The classification is not vacuous: sim is above mpc, hunt above sim, report above hunt."""
    assert _layer("provesafe.mpc.model")[0] < _layer("provesafe.sim.engine")[0]
    assert _layer("provesafe.sim.engine")[0] < _layer("provesafe.hunt.hunter")[0]
    assert _layer("provesafe.hunt.hunter")[0] < _layer("provesafe.report.build")[0]
    assert "cli" == _layer("provesafe.sim.command")[1]
    assert any(t.startswith("provesafe.mpc") for t in _graph()["provesafe.sim.engine"])

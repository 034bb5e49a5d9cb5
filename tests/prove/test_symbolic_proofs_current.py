"""The committed proofs/lmk/symbolic/ are what `provesafe prove --symbolic --write-proofs` generates now.

Compared: the outcome and the statement of every reading (certificates are found by a floating-point LP and
may differ in their coefficients between machines; each is an exact identity either way, re-checked by
test_symbolic_known_answers and below)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from provesafe.catalog import get_protocol
from provesafe.prove.parametric import certificate as cert
from provesafe.prove.parametric.run import run_prove_symbolic

ROOT = Path(__file__).resolve().parents[2] / "proofs" / "lmk" / "symbolic"
FAST = ["platoon.spacing-floor"]


def _committed() -> dict[tuple[str, str], tuple[str, str]]:
    rows = json.loads((ROOT / "results.json").read_text(encoding="utf-8"))["obligations"]
    return {(r["id"], json.dumps(r["interpretation"], sort_keys=True)): (r["outcome"], r["statement"]) for r in rows}


def _compare(ids: list[str] | None) -> None:
    old = _committed()
    res = run_prove_symbolic(get_protocol("lmk"), ids)
    for r in res.results:
        key = (r.id, json.dumps(r.interpretation, sort_keys=True))
        assert key in old, f"{key}: not in proofs/lmk/symbolic/results.json: run provesafe prove --symbolic " \
                           "--write-proofs"
        assert old[key] == (r.evidence["outcome"], r.reason), \
            f"proofs/lmk/symbolic/{r.id} is stale: run provesafe prove --symbolic --write-proofs"


def test_fast_symbolic_proofs_are_current():
    """The cheap obligations' symbolic outcomes match a fresh run."""
    _compare(FAST)


@pytest.mark.slow
def test_all_symbolic_proofs_are_current():
    """Every committed obligation's symbolic outcome matches a fresh run (the obligations not in results.json are
    listed by the run's summary as not written yet)."""
    committed = sorted({oid for oid, _ in _committed()})
    _compare(committed)


def _walk(x):
    if isinstance(x, dict):
        if {"target", "terms", "conditions"} <= set(x):
            yield x
        for v in x.values():
            yield from _walk(v)
    elif isinstance(x, list):
        for v in x:
            yield from _walk(v)


@pytest.mark.parametrize("name", ["d0.floor.json", "thm1.no-collision.json", "thm3.ds-dominates-d0.json"])
def test_committed_certificates_hold(name):
    """Every certificate in a committed symbolic proof, read back from JSON and expanded, is an identity."""
    n = 0
    for c in _walk(json.loads((ROOT / name).read_text(encoding="utf-8"))):
        assert cert.from_dict(c).holds(), c["target"]
        n += 1
    assert n >= 1


@pytest.mark.slow
def test_every_committed_certificate_holds():
    """Every certificate of every committed symbolic proof is an exact identity."""
    for path in sorted(ROOT.glob("*.json")):
        if path.name == "results.json":
            continue
        for c in _walk(json.loads(path.read_text(encoding="utf-8"))):
            assert cert.from_dict(c).holds(), (path.name, c["target"])

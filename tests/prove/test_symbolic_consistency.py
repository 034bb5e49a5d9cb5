"""The symbolic verdicts, instantiated at the paper's parameters, agree with the per-set verdicts, per reading.

proved for all parameters => proved per set; a family => refuted per set; a condition => the per-set verdict is
the condition's truth value at the paper's parameters (the cell that contains them: proved or refuted). The
committed files are compared (all obligations, fast), and a few obligations are also run live.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import sympy as sp

from provesafe.catalog import get_protocol
from provesafe.expr import parse_expression
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.prove import run_prove
from provesafe.prove.obligations import SPECS
from provesafe.prove.parametric.certificate import symbols
from provesafe.prove.parametric.decision import Settings
from provesafe.prove.parametric.run import reference, run_obligation

ROOT = Path(__file__).resolve().parents[2] / "proofs" / "lmk"
PAPER = load_params("paper")
#: per-set verdicts known to be weaker than the truth (the per-set method's limits, issue #13 item 5)
PER_SET_INCOMPLETE = {"thm1.recursive-feasibility", "lemma2.condition"}


def _holds(cell: dict[str, Any], values: dict[sp.Symbol, sp.Expr], horizon: int) -> bool:
    if cell["horizon"] == "N = 1" and horizon != 1:
        return False
    if cell["horizon"] == "N >= 2" and horizon < 2:
        return False
    if cell["d_min_zero"] and values[sp.Symbol("d_min", real=True, nonnegative=True)] != 0:
        return False
    for text, strict in cell["exprs"]:
        x = parse_expression(text, field="cell condition", allowed=symbols()).xreplace(values)
        if not (x > 0 if strict else x >= 0):
            return False
    return True


def expected_per_set(row: dict[str, Any], params=PAPER) -> str | None:
    """The per-set verdict the symbolic row predicts at *params* (None: no prediction)."""
    outcome = row["evidence"]["outcome"] if "evidence" in row else row["outcome"]
    cells = row["evidence"].get("cells", []) if "evidence" in row else row.get("cells", [])
    if outcome == "proved":
        return "proved"
    if outcome == "family":
        return "refuted"
    if outcome in ("condition", "partial"):
        vals = dict(params.subs("iv"))
        inside = [c for c in cells if _holds(c, vals, params.horizon)]
        assert len({c["status"] for c in inside}) <= 1, f"{row['id']}: the paper's parameters lie in cells of " \
                                                        f"different status"
        status = inside[0]["status"] if inside else None
        if outcome == "condition":
            assert status in ("proved", "refuted"), f"{row['id']}: the paper's parameters lie in no decided cell"
        return status if status in ("proved", "refuted") else None
    return None


def _check(sym_rows: list[dict[str, Any]], per_rows: list[dict[str, Any]]) -> int:
    per = {(r["id"], json.dumps(r["interpretation"], sort_keys=True)): r["verdict"] for r in per_rows}
    n = 0
    for row in sym_rows:
        want = expected_per_set(row)
        if want is None:
            continue
        got = per.get((row["id"], json.dumps(row["interpretation"], sort_keys=True)))
        assert got is not None, f"{row['id']} {row['interpretation']}: no per-set row for this reading"
        if got == "unknown" and row["id"] in PER_SET_INCOMPLETE:
            continue
        assert want == got, f"{row['id']} {row['interpretation']}: symbolic predicts {want}, per-set says {got}"
        n += 1
    return n


def test_committed_symbolic_results_agree_with_committed_per_set_results():
    """Every committed symbolic verdict, at the paper's parameters, is the committed per-set verdict."""
    sym = json.loads((ROOT / "symbolic" / "results.json").read_text(encoding="utf-8"))["obligations"]
    per = json.loads((ROOT / "paper" / "results.json").read_text(encoding="utf-8"))["obligations"]
    assert _check(sym, per) >= 100


LIVE = ["platoon.spacing-floor"]
LIVE_SLOW = ["fig5.initial-condition", "d0.floor", "thm3.ds-dominates-d0", "thm2.iv-follower-distance",
             "fig4.initial-condition", "fig4.platoon-spacing", "lemma2.condition", "mpc.prediction-sound",
             "thm1.invariance"]


@pytest.mark.parametrize("oid", [*LIVE, *(pytest.param(o, marks=pytest.mark.slow) for o in LIVE_SLOW)])
def test_live_symbolic_agrees_with_per_set(oid):
    """A fresh symbolic run agrees with a fresh per-set run at the paper's parameters, reading by reading."""
    lmk = get_protocol("lmk")
    per = run_prove(lmk, PAPER, obligations=[oid])
    st = Settings(include=(reference(1),))
    sym = [run_obligation(SPECS[oid], lmk, Interpretation(r.interpretation), st) for r in per.results]
    rows = [{**s.to_dict(), "id": oid} for s in sym]
    assert _check(rows, [r.to_dict() for r in per.results]) >= 1


SAMPLED = ["d0.floor", "platoon.spacing-floor"]
SAMPLED_SLOW = ["thm3.ds-dominates-d0", "thm2.iv-follower-distance", "hv.rule-no-collision", "thm1.no-collision"]


def _sampled_params(n: int = 3):
    from provesafe.prove.parametric.space import WHOLE, sample
    return [p.with_(name=f"sample{k}") for k, p in enumerate(sample(WHOLE, n, seed=11))]


@pytest.mark.parametrize("oid", [*SAMPLED, *(pytest.param(o, marks=pytest.mark.slow) for o in SAMPLED_SLOW)])
def test_committed_symbolic_results_agree_with_per_set_at_sampled_parameters(oid):
    """Each committed symbolic verdict, instantiated at parameter sets other than the paper's (sampled exactly,
    d_min = 0 and unequal decelerations included), is the verdict a fresh per-set run gives there: never the
    opposite verdict, and the same verdict wherever the per-set engine decides."""
    sym = [r for r in json.loads((ROOT / "symbolic" / "results.json").read_text(encoding="utf-8"))["obligations"]
           if r["id"] == oid]
    assert sym, f"{oid}: not in proofs/lmk/symbolic/results.json"
    lmk = get_protocol("lmk")
    agreed = 0
    for params in _sampled_params():
        per = {json.dumps(r.interpretation, sort_keys=True): r.verdict.value
               for r in run_prove(lmk, params, obligations=[oid]).results}
        for row in sym:
            want = expected_per_set(row, params)
            got = per.get(json.dumps(row["interpretation"], sort_keys=True))
            if want is None or got is None or got == "unknown":
                continue
            assert want == got, f"{oid} {row['interpretation']} at {params.to_dict()}: symbolic predicts {want}, " \
                                f"per-set says {got}"
            agreed += 1
    assert agreed >= 1

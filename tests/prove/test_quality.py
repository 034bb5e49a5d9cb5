"""Deliberately broken variants are refuted (with a replayed counterexample) where the paper is not."""

from __future__ import annotations

from pathlib import Path

import pytest

from provesafe.catalog import get_protocol
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.prove import run_prove

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "variants"


def fixture(name: str) -> str:
    """The path of a test-fixture variant (deliberately broken or conservative; not shipped)."""
    return str(FIXTURES / f"{name}.toml")


PAPER = load_params("paper")

BROKEN = [
    ("broken-d0-half-stop", "thm1.invariance", "d0.sign=floor"),
    ("broken-d0-sign-ah2", "thm1.invariance", "d0.sign=floor"),
    ("broken-hv-rule-ai", "hv.rule-realisable-hv-leader", "d0.sign=floor"),
    ("broken-prediction-hold", "mpc.prediction-sound", "default"),
    ("broken-d0-no-dmin", "platoon.spacing-floor", "default"),
]


def _one(protocol: str, oid: str, reading: str):
    proto = get_protocol(protocol if protocol in ("lmk", "lmk-repaired") else fixture(protocol))
    r = run_prove(proto, PAPER, Interpretation.parse(reading), obligations=[oid])
    assert 1 == len(r.results)
    return r.results[0]


@pytest.mark.parametrize(("variant", "oid", "reading"), BROKEN)
def test_broken_variant_is_refuted_with_replay(variant: str, oid: str, reading: str) -> None:
    """The broken variant's obligation is refuted and the counterexample replays exactly."""
    o = _one(variant, oid, reading)
    assert "refuted" == o.verdict.value
    assert o.counterexample is not None and o.counterexample["replayed"] is True
    assert o.counterexample["margin"].startswith("-")


@pytest.mark.parametrize(("variant", "oid", "reading"), BROKEN)
def test_paper_is_not_refuted_on_the_same_obligation(variant: str, oid: str, reading: str) -> None:
    """The paper's protocol is proved on the obligation each broken variant breaks."""
    assert "proved" == _one("lmk", oid, reading).verdict.value


@pytest.mark.parametrize(("oid", "reading"), [("d0.floor", "d0.sign=floor"), ("platoon.spacing-floor", "default"),
                                              ("thm1.no-collision", "default"), ("thm1.min-gap", "d0.sign=floor")])
def test_over_conservative_variant_is_not_refuted_where_it_strengthens(oid: str, reading: str) -> None:
    """D0 + 1 m is never refuted on the lower-bound claims it strengthens."""
    assert "proved" == _one("conservative-d0-plus1", oid, reading).verdict.value

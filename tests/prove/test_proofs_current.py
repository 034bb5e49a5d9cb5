"""The committed proofs/lmk/paper/ are what `provesafe prove --write-proofs` generates now."""

from __future__ import annotations

from pathlib import Path

import pytest

from provesafe.catalog import get_protocol
from provesafe.params import load_params
from provesafe.prove import run_prove, write_proofs

ROOT = Path(__file__).resolve().parents[2] / "proofs" / "lmk" / "paper"
FAST = ["d0.floor", "thm2.iv-follower-distance", "platoon.spacing-floor", "thm3.ds-dominates-d0",
        "lemma2.condition", "fig4.initial-condition", "fig4.platoon-spacing", "fig5.initial-condition",
        "hv.rule-realisable", "hv.rule-no-collision", "mpc.prediction-sound"]


def _compare(tmp: Path, ids: list[str] | None) -> None:
    result = run_prove(get_protocol("lmk"), load_params("paper"), obligations=ids)
    written = write_proofs(result, tmp)
    names = [p.name for p in written] if ids is None else [f"{i}.md" for i in ids]
    for name in names:
        new = (tmp / "lmk" / "paper" / name).read_text(encoding="utf-8")
        old = (ROOT / name).read_text(encoding="utf-8")
        assert old == new, f"proofs/lmk/paper/{name} is stale: run provesafe prove --write-proofs"


def test_fast_proofs_are_current(tmp_path: Path) -> None:
    """The cheap obligations' proof files match a fresh run."""
    _compare(tmp_path, FAST)


@pytest.mark.slow
def test_all_proofs_are_current(tmp_path: Path) -> None:
    """Every proof file (and results.json) matches a fresh run."""
    _compare(tmp_path, None)

"""Reports: the folder is written atomically, verdicts are deterministic, the committed report is current."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from provesafe.catalog import get_protocol
from provesafe.params import load_params
from provesafe.report.build import build_report
from provesafe.report.settings import Settings
from provesafe.report.verdicts import SCHEMA

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "variants"


def fixture(name: str) -> str:
    """The path of a test-fixture variant (deliberately broken or conservative; not shipped)."""
    return str(FIXTURES / f"{name}.toml")


ROOT = Path(__file__).resolve().parents[2]
COMMITTED = ROOT / "reports" / "lmk-paper"
# The report machinery (folder, files, atomicity, determinism) on a prove stage of two quick obligations: seconds,
# not minutes. The hunt stage's own determinism is tests/hunt/test_determinism.py; a whole report is -m slow.
SMALL = Settings(seed=0, stages=("prove",), obligations=("d0.floor", "fig4.initial-condition"), workers=1)
HUNT = Settings(seed=0, hunt_examples=8, certify_cells=4, certify_depth=2, stages=("hunt",), workers=1)


def test_small_report_has_every_file(tmp_path: Path) -> None:
    """A report folder holds index.html, report.md, verdicts.json and figures/."""
    res = build_report(get_protocol("lmk"), load_params("paper"), out_dir=tmp_path / "r", settings=SMALL)
    for name in ("index.html", "report.md", "verdicts.json", "figures"):
        assert (res.out_dir / name).exists()
    doc = json.loads((res.out_dir / "verdicts.json").read_text())
    assert SCHEMA == doc["schema"]
    assert doc["verdicts"], "a report without verdict rows"
    assert "<html" in (res.out_dir / "index.html").read_text()


def test_two_runs_give_the_same_verdicts(tmp_path: Path) -> None:
    """Runs are deterministic: the same verdicts.json twice."""
    a = build_report(get_protocol("lmk"), load_params("paper"), out_dir=tmp_path / "a", settings=SMALL)
    b = build_report(get_protocol("lmk"), load_params("paper"), out_dir=tmp_path / "b", settings=SMALL)
    assert (a.out_dir / "verdicts.json").read_text() == (b.out_dir / "verdicts.json").read_text()


@pytest.mark.slow
def test_two_hunt_reports_give_the_same_verdicts(tmp_path: Path) -> None:
    """Hunting reports are deterministic for a seed: the same verdicts.json twice."""
    a = build_report(get_protocol("lmk"), load_params("paper"), out_dir=tmp_path / "a", settings=HUNT)
    b = build_report(get_protocol("lmk"), load_params("paper"), out_dir=tmp_path / "b", settings=HUNT)
    assert (a.out_dir / "verdicts.json").read_text() == (b.out_dir / "verdicts.json").read_text()


def test_interrupted_report_leaves_the_old_one(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A run that fails half-way leaves the previous report untouched and no temporary folder."""
    out = tmp_path / "r"
    build_report(get_protocol("lmk"), load_params("paper"), out_dir=out, settings=SMALL)
    before = (out / "verdicts.json").read_text()
    from provesafe.report import build

    def boom(*args: object, **kwargs: object) -> str:
        raise KeyboardInterrupt

    monkeypatch.setattr(build, "render_html", boom)
    with pytest.raises(KeyboardInterrupt):
        build_report(get_protocol("lmk"), load_params("paper"), out_dir=out, settings=SMALL)
    assert before == (out / "verdicts.json").read_text()
    assert ["r"] == sorted(p.name for p in tmp_path.iterdir())


def test_committed_report_matches_committed_proofs() -> None:
    """The committed report's prove rows agree with the committed proofs/ results."""
    doc = json.loads((COMMITTED / "verdicts.json").read_text())
    proofs = json.loads((ROOT / "proofs" / "lmk" / "paper" / "results.json").read_text())
    expected = sorted((o["id"], json.dumps(o["interpretation"], sort_keys=True), o["verdict"])
                      for o in proofs["obligations"])
    actual = sorted((r["id"], json.dumps(r["interpretation"], sort_keys=True), r["verdict"])
                    for r in doc["verdicts"] if r["engine"] == "prove")
    assert expected == actual


def test_readme_shows_the_committed_summary() -> None:
    """The README's summary block is the committed report's summary."""
    doc = json.loads((COMMITTED / "verdicts.json").read_text())
    readme = (ROOT / "README.md").read_text()
    for line in doc["summary"]:
        assert line in readme


@pytest.mark.slow
def test_fresh_report_reproduces_the_committed_verdicts(tmp_path: Path) -> None:
    """`provesafe report` run afresh gives the committed verdicts.json (same settings)."""
    committed = json.loads((COMMITTED / "verdicts.json").read_text())
    cmd = [sys.executable, "-m", "provesafe.cli", "report", "--out", str(tmp_path / "r")]
    s = committed["settings"]
    cmd += ["--seed", str(s["seed"]), "--hunt-budget", str(s["hunt_examples"]), "--cells", str(s["certify_cells"])]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    subprocess.run(cmd, check=False, env=env, timeout=1800)
    fresh = json.loads((tmp_path / "r" / "verdicts.json").read_text())
    assert committed["verdicts"] == fresh["verdicts"]


def test_audit_cli_of_a_weakened_variant_exits_1(tmp_path: Path) -> None:
    """`provesafe audit` exits 1 on a safety regression (min-gap held for lmk-repaired, fails for a variant keeping
    d_min/2) and writes audit.json; the classification itself is tested in test_findings.py."""
    cmd = [sys.executable, "-m", "provesafe.cli", "audit", fixture("repaired-weak-d0"), "--against", "lmk-repaired",
           "--stages", "prove", "--obligation", "thm1.min-gap", "--interpretation", "ds.dmin=with-dmin",
           "--workers", "1", "--out", str(tmp_path / "a")]
    out = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=str(ROOT)), timeout=600)
    assert 1 == out.returncode, out.stderr
    assert "Traceback" not in out.stderr
    doc = json.loads((tmp_path / "a" / "audit.json").read_text())
    assert doc["worse"]
    assert any(c["id"] == "thm1.min-gap" and c["variant"] == "refuted" for c in doc["new_refutations"])


@pytest.mark.slow
def test_audit_of_a_broken_variant_exits_1(tmp_path: Path) -> None:
    """An audit exits 1 when the variant is refuted where the paper's protocol is not."""
    cmd = [sys.executable, "-m", "provesafe.cli", "audit", fixture("hunt-broken-weak-brake"), "--stages", "hunt",
           "--hunt-budget", "10", "--known", "none", "--workers", "1", "--out", str(tmp_path / "a")]
    out = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=str(ROOT)), timeout=600)
    assert 1 == out.returncode, out.stderr
    assert "Traceback" not in out.stderr
    doc = json.loads((tmp_path / "a" / "audit.json").read_text())
    assert doc["worse"]
    assert any(c["id"] == "hunt.collision" and c["variant"] == "refuted" for c in doc["new_refutations"])


def test_stored_counterexamples_are_split_by_world(tmp_path: Path) -> None:
    """seed_known copies every stored lmk file once: the multi-lane ones to the multi-lane hunt only."""
    from provesafe.report.stages import seed_known

    proto = get_protocol("lmk")
    stored = sorted((ROOT / "counterexamples" / "lmk").glob("*/*.json"))
    n_sl = seed_known(str(ROOT / "counterexamples"), proto, tmp_path / "sl", multi_lane=False)
    n_ml = seed_known(str(ROOT / "counterexamples"), proto, tmp_path / "ml", multi_lane=True)
    assert len(stored) == n_sl + n_ml
    assert (tmp_path / "ml" / "lmk" / "collision" / "52dfe34d21bd.json").exists()
    assert not (tmp_path / "sl" / "lmk" / "collision" / "52dfe34d21bd.json").exists()


@pytest.mark.slow
def test_report_replays_the_stored_multi_lane_collision(tmp_path: Path) -> None:
    """With the committed folder as --known, the exactly replayed multi-lane collision is a refuted row."""
    settings = Settings(seed=0, hunt_examples=4, certify_cells=4, certify_depth=2, stages=("hunt",), workers=1,
                        known_dir=str(ROOT / "counterexamples"))
    res = build_report(get_protocol("lmk"), load_params("paper"), out_dir=tmp_path / "r", settings=settings)
    doc = json.loads((res.out_dir / "verdicts.json").read_text())
    rows = {r["id"]: r for r in doc["verdicts"]}
    assert "refuted" == rows["hunt.multi-lane.collision"]["verdict"]
    assert rows["hunt.multi-lane.collision"]["evidence"].endswith("52dfe34d21bd.json")


def test_report_rejects_a_missing_known_folder(tmp_path: Path) -> None:
    """--known naming no folder is bad input: exit 2 and the flag named, no traceback."""
    cmd = [sys.executable, "-m", "provesafe.cli", "report", "--known", str(tmp_path / "nope"), "--out",
           str(tmp_path / "r")]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    assert 2 == proc.returncode
    assert "--known" in proc.stderr and "Traceback" not in proc.stderr

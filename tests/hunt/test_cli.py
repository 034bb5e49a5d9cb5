"""``provesafe hunt`` / ``provesafe replay``: exit codes and output."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from provesafe.cli import main

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "variants"


def fixture(name: str) -> str:
    """The path of a test-fixture variant (deliberately broken or conservative; not shipped)."""
    return str(FIXTURES / f"{name}.toml")


ROOT = Path(__file__).resolve().parents[2] / "counterexamples"


def _one_file() -> Path:
    files = sorted(ROOT.rglob("*.json"))
    assert files
    return min(files, key=lambda f: (json.loads(f.read_text())["scenario"]["steps"], f.name))  # the quickest replay


def test_replay_reproducing_file_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Replaying a committed counterexample exits 1 and says REPRODUCES; --plot writes a PNG."""
    src = _one_file()
    f = tmp_path / src.name
    shutil.copy(src, f)
    assert 1 == main(["replay", str(f), "--plot"])
    assert "REPRODUCES" in capsys.readouterr().out
    assert f.with_suffix(".png").exists()


def test_replay_malformed_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A malformed file exits 2 with the field named."""
    data = json.loads(_one_file().read_text())
    data["scenario"]["vehicles"][0]["v"] = "fast"
    data.pop("hash")
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(data))
    assert 2 == main(["replay", str(f), "--format", "json"])
    out = json.loads(capsys.readouterr().out)
    assert "scenario.vehicles[0].v" in out["files"][0]["error"]


def test_hunt_bad_budget_exits_2() -> None:
    """A non-positive --budget is a usage error."""
    assert 2 == main(["hunt", "--budget", "-1"])


def test_hunt_finding_nothing_exits_0(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A short hunt that finds nothing exits 0 and reports how much it searched, not 'safe'."""
    code = main(["hunt", "--variant", fixture("hunt-conservative-brickwall"), "--property", "collision",
                 "--kind", "pair",
                 "--max-examples", "5", "--out", str(tmp_path), "--format", "json"])
    out = json.loads(capsys.readouterr().out)
    assert 0 == code
    assert 5 == out["properties"]["collision"]["examples"]
    assert "not evidence of safety" in out["properties"]["collision"]["message"] or \
        out["properties"]["collision"]["status"] == "none"


def test_hunt_new_violation_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A hunt that finds a new violation exits 1 and writes it; a second hunt knows it (exit 0)."""
    args = ["hunt", "--variant", fixture("hunt-broken-no-dmin"), "--property", "min-gap", "--kind", "pair",
            "--max-examples", "10", "--out", str(tmp_path)]
    assert 1 == main(args)
    written = sorted(tmp_path.rglob("*.json"))
    assert 1 == len(written)
    assert 0 == main(args)
    assert written == sorted(tmp_path.rglob("*.json"))
    assert "known violation" in capsys.readouterr().out

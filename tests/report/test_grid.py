"""``provesafe report --grid``: the index (one row per set, one column per obligation group, per-property maps with
the symbolic boundary), resume, interruption, bad grids. Every run is the prove stage of one quick obligation."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from provesafe.cli import main

GRID = """name = "g"
h = 0.01
d_min = [0, 1]
horizon = 10
lane_width = 3.7
[iv]
a_min = -8
a_max = 4
v_max = 42
[hv]
a_min = -6
a_max = 4
v_max = 42
"""
#: thm3.ds-min-gap: holds exactly when a_h h^2 + 2 d_min <= 0 (proofs/lmk/symbolic): at d_min = 0, not at d_min = 1
ARGS = ["report", "--stages", "prove", "--obligation", "thm3.ds-min-gap", "--known", "none", "--workers", "1",
        "--format", "json"]


def grid_file(tmp_path: Path, text: str = GRID) -> str:
    path = tmp_path / "g.toml"
    path.write_text(text)
    return str(path)


def run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main([*ARGS, *args])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(autouse=True)
def _in_repo(monkeypatch: pytest.MonkeyPatch) -> None:
    """The symbolic verdicts (proofs/lmk/symbolic/) are read relative to the working directory."""
    monkeypatch.chdir(Path(__file__).resolve().parents[2])


def test_index_has_a_row_per_set_a_column_per_group_and_the_boundary(capsys, tmp_path):
    out = tmp_path / "out"
    code, text, err = run(capsys, "--grid", grid_file(tmp_path), "--out", str(out))
    assert code == 1, err  # d_min = 1 refutes the minimal gap
    index = json.loads((out / "index.json").read_text())
    assert json.loads(text)["index"] == index
    assert index["schema"] == "provesafe.grid/1"
    assert [a["key"] for a in index["axes"]] == ["d_min"]
    assert [s["name"] for s in index["sets"]] == ["g-0", "g-1"]
    assert [g["key"] for g in index["groups"]] == ["thm3."]
    by_name = {s["name"]: s for s in index["sets"]}
    assert by_name["g-0"]["values"] == {"d_min": "0"} and by_name["g-1"]["values"] == {"d_min": "1"}
    assert by_name["g-0"]["properties"]["min-gap"] == "holds"
    assert by_name["g-1"]["properties"]["min-gap"] == "refuted"
    assert by_name["g-1"]["properties"]["collision"] == "not checked"
    assert by_name["g-1"]["groups"]["thm3."]["status"] == "refuted"
    for s in index["sets"]:  # each row's counts are those of its own report folder
        assert (out / s["folder"] / "index.html").is_file()
        assert json.loads((out / s["folder"] / "verdicts.json").read_text())["counts"] == s["counts"]
    gap = next(m for m in index["maps"] if m["property"] == "min-gap")
    assert (out / gap["figure"]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    [bound] = gap["boundaries"]
    assert bound["id"] == "thm3.ds-min-gap" and bound["outcome"] == "condition" and bound["drawn"]
    assert not bound["disagree"] and len(bound["agree"]) == 2 * len(bound["readings"])  # exact cell == per-set
    md = (out / "index.md").read_text()
    assert "| [g-1](lmk-g-1/report.md) | 1 |" in md and "REFUTED" in md and "a_h*h**2 + 2*d_min" in md
    html = (out / "index.html").read_text()
    assert "data:image/png;base64," in html and 'href="lmk-g-0/index.html"' in html


def test_resume_skips_finished_sets_and_an_interrupted_run_keeps_them(capsys, tmp_path, monkeypatch):
    from provesafe.report import build

    out = tmp_path / "out"
    real = build.build_report
    calls: list[str] = []

    def second_interrupted(protocol, params, **kw):
        calls.append(params.name)
        if params.name == "g-1":
            raise KeyboardInterrupt
        return real(protocol, params, **kw)

    monkeypatch.setattr(build, "build_report", second_interrupted)
    assert main([*ARGS, "--grid", grid_file(tmp_path), "--out", str(out)]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert (out / "lmk-g-0" / "verdicts.json").is_file() and (out / "done" / "g-0.json").is_file()
    assert not (out / "lmk-g-1").exists() and not (out / "index.json").exists()  # no partial index
    monkeypatch.setattr(build, "build_report", real)
    calls.clear()

    def counted(protocol, params, **kw):
        calls.append(params.name)
        return real(protocol, params, **kw)

    monkeypatch.setattr(build, "build_report", counted)
    code, text, _ = run(capsys, "--grid", grid_file(tmp_path), "--out", str(out), "--resume")
    assert code == 1 and calls == ["g-1"]
    assert [s["resumed"] for s in json.loads(text)["sets"]] == [True, False]
    first = (out / "index.json").read_text()
    calls.clear()
    code, _, _ = run(capsys, "--grid", grid_file(tmp_path), "--out", str(out), "--resume")
    assert calls == [] and (out / "index.json").read_text() == first
    # other budgets: nothing is kept
    code, _, err = run(capsys, "--grid", grid_file(tmp_path), "--out", str(out), "--resume", "--seed", "1")
    assert calls == ["g-0", "g-1"] and "recomputing g-0" in err


def test_a_set_that_fails_validation_names_the_set_and_key(capsys, tmp_path):
    bad = GRID.replace("a_min = -6", "a_min = [-6, -9]")  # set g-1 (d_min 0, hv.a_min -9) brakes HVs harder
    out = tmp_path / "out"
    code, _, err = run(capsys, "--grid", grid_file(tmp_path, bad), "--out", str(out))
    assert code == 2 and "Traceback" not in err
    assert "'g-1'" in err and "hv.a_min = -9" in err and "key iv.a_min" in err
    assert not out.exists()


def test_too_many_sets_is_refused_before_any_work(capsys, tmp_path, monkeypatch):
    from provesafe.report.grid import plan

    monkeypatch.setattr(plan, "MAX_SETS", 1)
    out = tmp_path / "out"
    code, _, err = run(capsys, "--grid", grid_file(tmp_path), "--out", str(out))
    assert code == 2 and "--grid" in err and "2 parameter sets" in err and "d_min (2 values)" in err
    assert not out.exists()


def test_a_foreign_folder_is_not_written_into(capsys, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    code, _, err = run(capsys, "--grid", grid_file(tmp_path), "--out", str(out))
    assert code == 2 and "--out" in err and "--force" in err
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


def test_resume_and_scheduler_need_a_grid(capsys):
    for flag in (["--resume"], ["--scheduler", "tcp://127.0.0.1:1"]):
        code, _, err = run(capsys, *flag)
        assert code == 2 and flag[0] in err and "--grid" in err


class _Proto:
    id = "lmk"

    def __init__(self, digest: str) -> None:
        self.digest = digest

    def hash(self) -> str:
        return self.digest


def _symbolic_file(root: Path, digest: str, expr: str) -> None:
    path = root / "proofs" / "lmk" / "symbolic" / "results.json"
    path.parent.mkdir(parents=True)
    cells = [{"status": "proved", "exprs": [[expr, False]], "conditions": [expr], "horizon": "N >= 1",
              "d_min_zero": False}]
    path.write_text(json.dumps({"protocol_hash": digest, "obligations": [
        {"id": "thm3.ds-min-gap", "interpretation": {}, "outcome": "condition", "statement": "s", "cells": cells}]}))


def test_symbolic_cells_are_read_as_data_never_run(tmp_path, monkeypatch):
    """A cell condition that is code is rejected by the whitelist parser (no boundary), a sane one is exact."""
    from provesafe.params import load_params
    from provesafe.report.grid.boundary import exact_status, load_partitions

    monkeypatch.chdir(tmp_path)
    _symbolic_file(tmp_path, "abc", "__import__('os').system('touch pwned')")
    parts, note = load_partitions(_Proto("abc"))
    assert note == "" and parts.get(("thm3.ds-min-gap", "{}")) is None and not (tmp_path / "pwned").exists()
    (tmp_path / "proofs").rename(tmp_path / "old")
    _symbolic_file(tmp_path, "abc", "-a_h*h**2 - 2*d_min")  # holds exactly when a_h h^2 + 2 d_min <= 0
    part = load_partitions(_Proto("abc"))[0].get(("thm3.ds-min-gap", "{}"))
    paper = load_params("paper")
    assert exact_status(part, paper.with_(d_min=0)) == "proved"
    assert exact_status(part, paper.with_(d_min=1)) is None  # outside every cell: no prediction


def test_symbolic_verdicts_of_another_protocol_definition_draw_no_boundary(tmp_path, monkeypatch):
    from provesafe.report.grid.boundary import load_partitions

    monkeypatch.chdir(tmp_path)
    _symbolic_file(tmp_path, "abc", "d_min")
    parts, note = load_partitions(_Proto("other"))
    assert not parts and "another definition" in note
    assert "does not exist" in load_partitions(type("P", (), {"id": "nope", "hash": lambda self: "x"})())[1]

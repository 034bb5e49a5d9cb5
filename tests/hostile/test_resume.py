"""`certify --resume` reuses a stored result only when everything that determines it is the same, and an
interrupted `certify --grid` keeps every finished set."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import provesafe.certify.command as certify_command

from .conftest import cli, params_file, snapshot, write

BASE = ["certify", "--claim", "prediction-sound", "--claim", "braking-feasible", "--rule", "single.hv",
        "--interpretation", "model.hv-mpc=mpc",
        "--cells", "1", "--depth", "1", "--no-crosscheck", "--workers", "1"]  # in this process: tasks are patched


class Called(Exception):
    """_task was called: the stored result was not reused."""


def _forbid(monkeypatch: pytest.MonkeyPatch) -> None:
    """Any certify run of a parameter set (one set or a grid: both end in ``_finish``) raises ``Called``."""
    def finish(res, protocol, **_):  # type: ignore[no-untyped-def]
        raise Called(str((res.params or {}).get("name")))

    monkeypatch.setattr(certify_command, "_finish", finish)


@pytest.fixture(scope="module")
def stored(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One real tiny run into OUT (params file p.toml, the paper's values)."""
    from provesafe.cli import main

    root = tmp_path_factory.mktemp("resume")
    p = params_file(root, "horizon = 10", "horizon = 2")  # short horizon: a fast run
    assert 1 == main([*BASE, "--params", str(p), "--out", str(root / "out")])
    return root


def test_same_settings_reuse_the_stored_result(stored, monkeypatch, capsys):
    _forbid(monkeypatch)
    run = cli(capsys, *BASE, "--params", stored / "p.toml", "--out", stored / "out", "--resume", "--format", "json")
    assert 1 == run.code  # the stored result: refuted
    assert "recomputing" not in run.err
    assert "refuted" in {o["verdict"] for o in json.loads(run.out)["obligations"]}


def _with(flag: str, value: str) -> list[str]:
    args = list(BASE)
    args[args.index(flag) + 1] = value
    return args


CHANGES = {
    "depth": _with("--depth", "2"),
    "cells": _with("--cells", "2"),
    "claims": _with("--claim", "braking-feasible"),
    "rules": _with("--rule", "single.iv.follower-iv"),
    "readings": _with("--interpretation", "lead.clip=none"),
    "cross-check": [a for a in BASE if a != "--no-crosscheck"],
}


@pytest.mark.parametrize("what", list(CHANGES))
def test_any_difference_recomputes(stored, monkeypatch, capsys, what):
    """Other depth, cells, claims, rules, readings or cross-check: the stored result is not reused."""
    _forbid(monkeypatch)
    with pytest.raises(Called):
        cli(capsys, *CHANGES[what], "--params", stored / "p.toml", "--out", stored / "out", "--resume")


def test_other_params_values_under_the_same_name_recompute(stored, monkeypatch, capsys, tmp_path):
    other = params_file(tmp_path, "horizon = 10", "horizon = 3")  # also named paper: the same result file name
    _forbid(monkeypatch)
    with pytest.raises(Called):
        cli(capsys, *BASE, "--params", other, "--out", stored / "out", "--resume")


def test_a_malformed_stored_result_is_recomputed_not_fatal(stored, monkeypatch, capsys, tmp_path):
    out = tmp_path / "out"
    write(out / "paper.json", "[" * 100_000)
    write(out / "paper.certificate.json", "{}")
    _forbid(monkeypatch)
    before = snapshot(out)
    run = cli(capsys, *BASE, "--params", stored / "p.toml", "--out", out, "--resume")
    assert 2 == run.code and "--force" in run.err and "paper.json" in run.err  # not certify's file: not replaced
    assert before == snapshot(out)
    with pytest.raises(Called):
        cli(capsys, *BASE, "--params", stored / "p.toml", "--out", out, "--resume", "--force")


def test_interrupted_grid_keeps_every_finished_set(monkeypatch, capsys, tmp_path):
    """A grid interrupted in its second set keeps the first one's result and certificate; --resume then
    computes only the rest."""
    grid = write(tmp_path / "g.toml", (Path(params_file(tmp_path)).read_text().replace('name = "paper"', 'name = "g"')
                                      .replace("d_min = 2", "d_min = [2, 3]").replace("horizon = 10", "horizon = 2")))
    real = certify_command._task
    calls: list[str] = []

    def task(job):  # type: ignore[no-untyped-def]
        calls.append(job[1].name)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(job)

    monkeypatch.setattr(certify_command, "_task", task)
    out = tmp_path / "out"
    run = cli(capsys, *BASE, "--grid", grid, "--out", out)
    assert 130 == run.code and "interrupted" in run.err
    assert ["g-0", "g-1"] == calls
    assert {"g-0.json", "g-0.certificate.json"} == {p.name for p in out.iterdir()}  # no temporary file left
    doc = json.loads((out / "g-0.certificate.json").read_text())
    assert doc["resume_key"] == json.loads((out / "g-0.json").read_text())["meta"]["resume_key"]
    _forbid(monkeypatch)
    with pytest.raises(Called, match="g-1"):
        cli(capsys, *BASE, "--grid", grid, "--out", out, "--resume")


def test_resume_key_is_a_function_of_everything(tmp_path):
    from provesafe.catalog import get_protocol
    from provesafe.interpretations import Interpretation
    from provesafe.params import load_params

    kw = {"claims": ["prediction-sound"], "rule_keys": None, "cells": 2, "depth": 1, "crosscheck": False,
          "budget_s": None}
    lmk, paper = get_protocol("lmk"), load_params("paper")
    key = certify_command.resume_key(lmk, paper, None, kw)
    assert key == certify_command.resume_key(lmk, paper, None, dict(kw))
    others = [certify_command.resume_key(get_protocol("d0-margin"), paper, None, kw),
              certify_command.resume_key(lmk, paper.with_(d_min=paper.d_min + 1), None, kw),
              certify_command.resume_key(lmk, paper, Interpretation(), kw),
              certify_command.resume_key(lmk, paper, None, {**kw, "budget_s": 5.0}),
              certify_command.resume_key(lmk, paper, None, {**kw, "rule_keys": ["single.hv"]})]
    assert key not in others and len(set(others)) == len(others)

"""The command line: the real console script in a subprocess (version, a hostile variant), the rest through
``provesafe.cli.main`` in this process (the same parser and exit codes, without an interpreter start each)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

EXE = shutil.which("provesafe")


def run(*args: str) -> subprocess.CompletedProcess[str]:
    cmd = [EXE, *args] if EXE else [sys.executable, "-m", "provesafe.cli", *args]
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2]))
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)


def here(capsys: pytest.CaptureFixture[str], *args: str) -> subprocess.CompletedProcess[str]:
    """``provesafe ARGS`` in this process, as a CompletedProcess (argparse's exit is caught)."""
    from provesafe.cli import main

    capsys.readouterr()
    try:
        code = main(list(args))
    except SystemExit as exc:
        code = int(exc.code or 0)
    cap = capsys.readouterr()
    return subprocess.CompletedProcess(list(args), code, cap.out, cap.err)


def test_version() -> None:
    """--version prints the version and exits 0."""
    out = run("--version")
    assert 0 == out.returncode
    assert "provesafe" in out.stdout


def test_list_shows_the_protocol_interpretations_and_params(capsys: pytest.CaptureFixture[str]) -> None:
    """provesafe list prints lmk, its interpretations and the shipped params."""
    out = here(capsys, "list")
    assert 0 == out.returncode
    for needle in ("lmk", "lead.index", "d0.sign", "paper", "D1"):
        assert needle in out.stdout


def test_list_json_is_one_object(capsys: pytest.CaptureFixture[str]) -> None:
    """--format json prints one JSON object."""
    out = here(capsys, "list", "--format", "json")
    data = json.loads(out.stdout)
    assert "lmk" == data["protocols"][0]["id"]


def test_list_shows_obligations_and_only_real_variants(capsys: pytest.CaptureFixture[str]) -> None:
    """provesafe list names every obligation with its claim, source and readings; test fixtures are not shipped."""
    data = json.loads(here(capsys, "list", "--format", "json").stdout)
    by_id = {o["id"]: o for o in data["obligations"]}
    assert "Theorem 1" in by_id["thm1.invariance"]["source"]
    assert "d0.sign" in by_id["thm1.invariance"]["readings"]
    assert by_id["thm1.invariance"]["claim"]
    assert {"prove", "certify", "hunt"} == {o["engine"] for o in data["obligations"]}
    names = {v["name"] for v in data["variants"]}
    assert "lmk-repaired" in names
    assert not {n for n in names if n.startswith(("broken-", "hunt-"))}


def test_hostile_variant_gets_exit_2_and_a_clear_message(tmp_path: Path) -> None:
    """A hostile variant file: exit 2, one paragraph naming the field, no traceback, nothing executed."""
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\nextends = "lmk"\n[distances]\nD0 = "__import__(\'os\').system(\'touch '
                   f'{tmp_path}/pwned\')"\n')
    out = run("prove", "--variant", str(bad))
    if "invalid choice" in out.stderr:  # prove not built: use the generic loader through certify/list
        pytest.skip("no engine command yet")
    assert 2 == out.returncode
    assert "Traceback" not in out.stderr
    assert "distances.D0" in out.stderr
    assert not (tmp_path / "pwned").exists()


def test_bad_params_get_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A params file with a positive a_min: exit 2 naming iv.a_min."""
    src = Path(__file__).resolve().parents[2] / "provesafe" / "data" / "params" / "paper.toml"
    bad = tmp_path / "fast.toml"
    bad.write_text(src.read_text().replace("a_min = -8", "a_min = 3.0"))
    out = here(capsys, "prove", "--params", str(bad))
    if "invalid choice" in out.stderr:
        pytest.skip("no engine command yet")
    assert 2 == out.returncode
    assert "iv.a_min" in out.stderr
    assert "Traceback" not in out.stderr


def test_unknown_command_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    """An unknown command exits 2 without a traceback."""
    out = here(capsys, "frobnicate")
    assert 2 == out.returncode
    assert "Traceback" not in out.stderr


def test_bad_flag_value_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    """An unknown --format value exits 2."""
    out = here(capsys, "list", "--format", "yaml")
    assert 2 == out.returncode
    assert "Traceback" not in out.stderr

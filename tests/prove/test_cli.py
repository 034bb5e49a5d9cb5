"""`provesafe prove` prints the issue's JSON and exits 1 when something is refuted."""

from __future__ import annotations

import json

import pytest

from provesafe.cli import main


def test_json_output_and_exit_code(capsys: pytest.CaptureFixture[str]) -> None:
    """A refuted obligation gives exit 1 and a counterexample with exact strings."""
    code = main(["prove", "--format", "json", "--obligation", "d0.floor", "--interpretation", "d0.sign=raw"])
    out = json.loads(capsys.readouterr().out)
    assert 1 == code
    (ob,) = out["obligations"]
    assert {"id", "claim", "interpretation", "verdict", "reason", "evidence", "counterexample"} <= set(ob)
    assert ("refuted", {"v": "0", "vL": "42"}, True) == (ob["verdict"], ob["counterexample"]["state"],
                                                          ob["counterexample"]["replayed"])
    assert "lmk" == out["protocol"]


def test_unknown_obligation_is_bad_input(capsys: pytest.CaptureFixture[str]) -> None:
    """A misspelt obligation id is reported in one paragraph with exit 2."""
    code = main(["prove", "--obligation", "d0.flor"])
    assert 2 == code
    assert "d0.floor" in capsys.readouterr().err


def test_proved_obligation_exits_zero(capsys: pytest.CaptureFixture[str]) -> None:
    """Nothing refuted: exit 0."""
    assert 0 == main(["prove", "--obligation", "platoon.spacing-floor"])
    assert "proved" in capsys.readouterr().out

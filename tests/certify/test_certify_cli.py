"""The certify command: results and certificates written, --check exit codes, --resume."""

from __future__ import annotations

import json

import pytest

from provesafe.cli import main


def test_certify_writes_and_checks(tmp_path, capsys):
    """A small run writes OUT/paper.json and a certificate that --check accepts (exit 0)."""
    out = tmp_path / "out"
    code = main(["certify", "--claim", "prediction-sound", "--rule", "single.iv.follower-iv", "--interpretation",
                 "lead.index=hold", "--cells", "4", "--depth", "2", "--out", str(out), "--format", "json"])
    assert 1 == code  # the hold prediction is refuted
    data = json.loads((out / "paper.json").read_text())
    assert {"refuted"} == {o["verdict"] for o in data["obligations"]}
    scope = ["--claim", "prediction-sound", "--rule", "single.iv.follower-iv"]
    assert 0 == main(["certify", "--check", str(out / "paper.certificate.json"), *scope])
    cert = json.loads((out / "paper.certificate.json").read_text())
    cert["problems"][0]["cells"][0]["bounds"][0][0] = "1/3"
    (out / "bad.json").write_text(json.dumps(cert))
    assert 1 == main(["certify", "--check", str(out / "bad.json"), *scope])
    (out / "broken.json").write_text("[]")
    assert 2 == main(["certify", "--check", str(out / "broken.json")])
    capsys.readouterr()
    assert 1 == main(["certify", "--claim", "prediction-sound", "--rule", "single.iv.follower-iv",
                      "--interpretation", "lead.index=hold", "--cells", "4", "--depth", "2", "--out", str(out),
                      "--resume"])
    assert "refuted" in capsys.readouterr().out


@pytest.mark.slow
def test_certify_figures(tmp_path, capsys):
    """--figures writes the verdict/margin heatmap of braking-feasible and the grid summary plot."""
    out = tmp_path / "out"
    code = main(["certify", "--claim", "braking-feasible", "--rule", "single.iv.follower-iv", "--interpretation",
                 "d0.sign=raw", "--cells", "2", "--depth", "1", "--no-crosscheck", "--out", str(out), "--figures",
                 "--format", "json"])
    capsys.readouterr()
    assert 1 == code  # the paper's D0 is refuted near a stopped follower
    assert (out / "figures" / "paper-braking-feasible.png").stat().st_size > 0
    assert (out / "figures" / "grid-summary.png").stat().st_size > 0

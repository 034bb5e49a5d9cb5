"""Shared pieces of the hostile-input suite: run the CLI in-process and check what it did.

Every test here plays a hostile or careless user: a tampered file, an absurd number, a conflicting option,
an output path that is wrong. Each asserts the exit code, that the message names the field, that no traceback
is printed and that no user file was modified or left behind.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from fractions import Fraction
from importlib import resources
from pathlib import Path
from typing import Any

import pytest

from provesafe.cli import main


def _shipped_paper_params() -> str:
    """The shipped paper.toml without comments and blank lines, so that tests can edit one ``key = value`` line
    (and ``v_max = 42\n[hv]``) by plain replacement; read from the package, never re-typed."""
    text = (resources.files("provesafe") / "data" / "params" / "paper.toml").read_text(encoding="utf-8")
    lines = (line.split("#", 1)[0].rstrip() for line in text.splitlines())
    return "".join(f"{line}\n" for line in lines if line)


PAPER = _shipped_paper_params()


@pytest.fixture(scope="session", autouse=True)
def _imported() -> None:
    """Import every command module once, so that a timed test times the work, not the imports."""
    from provesafe.cli import build_parser

    build_parser()


@dataclass
class Run:
    code: int
    out: str
    err: str


def cli(capsys: pytest.CaptureFixture[str], *args: str) -> Run:
    """Run ``provesafe ARGS`` in this process; never a traceback on stderr."""
    capsys.readouterr()
    code = main([str(a) for a in args])
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err, cap.err
    return Run(code, cap.out, cap.err)


def snapshot(root: Path) -> dict[str, str]:
    """sha256 of every file under *root* (hidden ones included), by relative path."""
    out = {}
    for p in sorted(root.rglob("*")):
        if p.is_file():
            out[p.relative_to(root).as_posix()] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


def params_file(tmp_path: Path, old: str | None = None, new: str | None = None, name: str = "p.toml") -> Path:
    text = PAPER if old is None else PAPER.replace(old, new or "", 1)
    assert old is None or old in PAPER
    return write(tmp_path / name, text)


def tiny_params() -> Any:
    """The paper's params with a horizon of 2 slots: the claims have 2 margins instead of 10, so certifying and
    re-checking them takes a tenth of the time."""
    from provesafe.params import load_params

    return load_params("paper").with_(horizon=2, name="tiny")


OUT_OF_MODEL = {"model.hv-mpc": "mpc"}
"""The readings the small certificates are computed under (see ``tiny_certificate``)."""


def tiny_certificate(box: dict[str, tuple[Fraction, Fraction]] | None = None,
                     claims: tuple[str, ...] = ("prediction-sound", "braking-feasible")) -> dict[str, Any]:
    """A small real certificate: claims on the single.hv row, default reading, 2 cells, depth 1, horizon 2."""
    from provesafe.catalog import get_protocol
    from provesafe.certify.certificate import certificate
    from provesafe.certify.run import certify
    from provesafe.interpretations import Interpretation

    # An HV row under MPC (5) is outside the paper's model (model.hv-mpc=mpc, an HV drives by the HV rule); it gives
    # a certified problem (prediction-sound, the HV's leader braking with a^h_min) and a refuted one
    # (braking-feasible at rest), which the tests need.
    res = certify(get_protocol("lmk"), tiny_params(), Interpretation(OUT_OF_MODEL), claims=list(claims),
                  rule_keys=["single.hv"], cells=2, depth=1, crosscheck=False, keep_cells=True, box=box)
    return json.loads(json.dumps(certificate(res)))


@pytest.fixture(scope="session")
def small_cert() -> dict[str, Any]:
    return tiny_certificate()

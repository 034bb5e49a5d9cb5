"""Every committed counterexample still shows its recorded violation (exact replay).

counterexamples/EXPECTED lists the files that must exist, so that an emptied or renamed directory
fails instead of silently passing.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from provesafe.hunt.counterexample import iter_files, load_counterexample, replay

ROOT = Path(__file__).resolve().parents[2] / "counterexamples"
EXPECTED = ROOT / "EXPECTED"


def _expected() -> list[str]:
    if not EXPECTED.exists():
        return []
    lines = [ln.strip() for ln in EXPECTED.read_text(encoding="utf-8").splitlines()]
    return [ln for ln in lines if ln and not ln.startswith("#")]


FILES = [p.relative_to(ROOT).as_posix() for p in iter_files(ROOT)] if ROOT.is_dir() else []
QUICK = {"lmk/invariant/e08d86d44d56.json", "lmk/mpc-infeasible/f5ef85e34b8a.json", "lmk/min-gap/81ad3b9924f6.json",
         "lmk/mpc-infeasible/f1c2eb1f673b.json"}
"""Files the default suite replays (a few seconds each at most); the others are replayed in the slow suite
(``-m slow``: 5-30 s each, exact rational replays of 250-381 slots)."""


def _param(name: str) -> object:
    return name if name in QUICK else pytest.param(name, marks=pytest.mark.slow)


def test_quick_replays_are_committed() -> None:
    """Every file the default suite replays exists (a renamed one would silently drop out of it)."""
    assert QUICK <= set(FILES)


def test_manifest_matches_directory() -> None:
    """The counterexample directory holds exactly the files the manifest lists (and is not empty)."""
    assert _expected(), "counterexamples/EXPECTED lists no files"
    assert sorted(_expected()) == sorted(FILES)


@pytest.mark.parametrize("name", [_param(n) for n in FILES])
def test_counterexample_reproduces(name: str) -> None:
    """The exact replay shows the recorded violation at the recorded step, vehicle and margin."""
    cx = load_counterexample(ROOT / name)
    rr = replay(cx, source=name)
    assert rr.protocol_matches, rr.message
    assert rr.reproduces, rr.message
    assert (cx.step, cx.vehicle, cx.margin, cx.margin_bounds) == (rr.step, rr.vehicle, rr.margin, rr.margin_bounds)
    assert rr.identical
    if cx.margin_bounds is not None:  # confirmed by interval arithmetic: the upper bound is a violation
        assert cx.margin is None and cx.margin_bounds[1] < 0


def test_an_interval_confirmed_counterexample_is_committed() -> None:
    """At least one committed file is confirmed by interval arithmetic (after a lane change starts turning)."""
    assert any(load_counterexample(ROOT / n).margin_bounds is not None for n in FILES)

"""Determinism: the same seed and max_examples give the same hunt."""

from __future__ import annotations

from pathlib import Path

from provesafe import get_protocol, load_params
from provesafe.hunt import hunt

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "variants"


def fixture(name: str) -> str:
    """The path of a test-fixture variant (deliberately broken or conservative; not shipped)."""
    return str(FIXTURES / f"{name}.toml")



def _summary(seed: int) -> dict:
    r = hunt(get_protocol(fixture("hunt-broken-no-quadratic")), load_params("paper"),
             properties=["collision", "invariant"],
             max_examples=8, shrink_limit=10, max_steps=120, seed=seed, out_dir=None)
    d = r.to_dict()
    for key in ("seconds",):
        d.pop(key)
    for p in d["properties"].values():
        p.pop("seconds")
        p.pop("first_hit_seconds")
    return d


def test_same_seed_same_result() -> None:
    """Two runs with seed 3 and 8 examples agree on everything but the time taken."""
    assert _summary(3) == _summary(3)


def test_hunt_ignores_hypothesis_local_constants() -> None:
    """During a hunt Hypothesis' pool of constants mined from local modules is empty, and restored after
    (otherwise a seeded hunt depends on where provesafe is installed)."""
    from hypothesis.internal.conjecture import providers

    from provesafe.hunt.generate import _no_local_constants

    original = providers._get_local_constants
    with _no_local_constants():
        inside = providers._get_local_constants()
        assert [0, 0, 0, 0] == [len(getattr(inside, f)) for f in ("integers", "floats", "bytes", "strings")]
    assert original is providers._get_local_constants

"""Quality: the hunter finds known bugs within a fixed example budget, and finds nothing in an
over-conservative protocol. This is what makes 'nothing found' on the paper's protocol mean something."""

from __future__ import annotations

from pathlib import Path

import pytest

from provesafe import get_protocol, load_params
from provesafe.hunt import hunt

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "variants"


def fixture(name: str) -> str:
    """The path of a test-fixture variant (deliberately broken or conservative; not shipped)."""
    return str(FIXTURES / f"{name}.toml")


PAPER = load_params("paper")
BUDGET = {"max_examples": 60, "shrink_limit": 25, "max_steps": 250, "out_dir": None, "seed": 0}

SOLVER_FREE = ("brake", "max-feasible", "min-feasible")
"""The IV choices of the default-suite hunts (``optimal`` solves an MPC per slot, about 100x slower)."""
SLOW = pytest.mark.slow
BROKEN = [  # the default suite keeps the variants other hunt tests compile anyway (test_cli, test_batch_screening)
    pytest.param("hunt-broken-half-quadratic", "collision", marks=SLOW),
    ("hunt-broken-no-quadratic", "collision"),
    pytest.param("hunt-broken-hv-behind-ignored", "collision", marks=SLOW),
    pytest.param("hunt-broken-weak-brake", "collision", marks=SLOW),
    pytest.param("hunt-broken-optimistic-prediction", "collision", marks=SLOW),
    ("hunt-broken-no-dmin", "min-gap"),
]


@pytest.mark.parametrize(("variant", "prop"), BROKEN)
def test_broken_variant_is_falsified(variant: str, prop: str) -> None:
    """A deliberately broken variant is falsified (exact replay) within 60 examples."""
    result = hunt(get_protocol(fixture(variant)), PAPER, properties=[prop], **BUDGET, iv_choices=SOLVER_FREE)
    outcome = result.properties[prop]
    assert "new" == outcome.status, result.text()
    assert outcome.replay is not None and outcome.replay.reproduces
    assert outcome.counterexample is not None and outcome.counterexample.margin is not None


@pytest.mark.slow
def test_conservative_variant_is_not_falsified() -> None:
    """The over-conservative brick-wall variant shows no collision within 30 examples (solver-free IV choices;
    the test below adds ``optimal`` and every property; the default suite's check is test_cli's
    test_hunt_finding_nothing_exits_0 on the same variant)."""
    result = hunt(get_protocol(fixture("hunt-conservative-brickwall")), PAPER, properties=["collision"],
                  **{**BUDGET, "max_examples": 30}, iv_choices=SOLVER_FREE)
    assert "none" == result.properties["collision"].status, result.text()
    assert 30 == result.properties["collision"].examples


@pytest.mark.slow
@pytest.mark.parametrize("prop", ["collision", "min-gap", "invariant", "mpc-infeasible", "hv-rule"])
def test_conservative_variant_is_not_falsified_long(prop: str) -> None:
    """The brick-wall variant survives 150 examples per property (no confirmed violation)."""
    result = hunt(get_protocol(fixture("hunt-conservative-brickwall")), PAPER, properties=[prop],
                  **{**BUDGET, "max_examples": 150})
    assert result.properties[prop].status in ("none", "float-only"), result.text()

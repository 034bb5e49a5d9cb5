"""The hunter's batch screening path scores a case exactly as the reference simulator's trace does."""

from __future__ import annotations

import math
import random
from pathlib import Path

from provesafe import Interpretation, get_protocol, load_params
from provesafe.hunt.evaluation import batchable, evaluate_many, evaluate_reference
from provesafe.hunt.random_search import random_search
from provesafe.hunt.strategies import RandomChooser, ScenarioSpace

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "variants"


def fixture(name: str) -> str:
    """The path of a test-fixture variant (deliberately broken or conservative; not shipped)."""
    return str(FIXTURES / f"{name}.toml")


PAPER = load_params("paper")


def test_batch_scores_and_guides_equal_the_trace_ones() -> None:
    """Scores, guides and violated properties agree (1e-9 m) between the two paths on drawn cases."""
    proto = get_protocol(fixture("hunt-broken-no-quadratic"))  # compiled by the other hunt tests too
    space = ScenarioSpace(proto, (PAPER,), Interpretation(), max_steps=40)
    chooser = RandomChooser(random.Random(5))
    cases = [c for c in (space.draw(chooser) for _ in range(20)) if batchable(c)]
    assert len(cases) >= 10
    for case, fast in zip(cases, evaluate_many(cases, proto, Interpretation()), strict=True):
        ref = evaluate_reference(case, proto, Interpretation())
        assert fast is not None and "batch" == fast.path
        if any(not math.isfinite(float(x)) for x in ref.trace.x.ravel()):  # type: ignore[union-attr]
            continue  # the reference engine's NaN u* (see provesafe.sim.batch)
        assert ref.violated == fast.violated
        assert sorted(ref.scores) == sorted(fast.scores)
        for table_ref, table_fast in ((ref.scores, fast.scores), (ref.guides, fast.guides)):
            for key, value in table_ref.items():
                assert math.isclose(value, table_fast[key], abs_tol=1e-9), (key, value, table_fast[key])


def test_random_search_counts_the_same_with_and_without_batches() -> None:
    """Chunked batch screening finds the first violation at the same draw as sequential screening."""
    proto = get_protocol(fixture("hunt-broken-no-quadratic"))
    space = ScenarioSpace(proto, (PAPER,), Interpretation(), max_steps=60,
                          iv_choices=("brake", "max-feasible", "min-feasible"))
    a = random_search(space, "collision", proto, max_simulations=16, seed=2, batch=True, batch_size=6)
    b = random_search(space, "collision", proto, max_simulations=16, seed=2, batch=False)
    assert a.first_hit == b.first_hit
    assert a.first_hit is not None
    assert a.batch_simulations == a.simulations

"""Issue 16 item 2: certify's total budget, its progress callback and partial results on SIGINT."""

from __future__ import annotations

from fractions import Fraction

import pytest

from provesafe.catalog import get_protocol
from provesafe.certify.run import CertifyInterrupted, certify
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.verdict import Verdict

BOX = {"vL": (Fraction(0), Fraction(2))}


def _run(**kw):
    """prediction-sound for one rule row: one problem per leader class (two), one variable, a small box."""
    return certify(get_protocol("lmk"), load_params("paper"), Interpretation(), claims=["prediction-sound"],
                   rule_keys=["single.iv.follower-iv"], cells=2, depth=2, box=BOX, crosscheck=False, **kw)


def test_progress_is_called_per_problem_and_changes_nothing():
    """The display's callback sees every problem in order with (decided, to go) counts; the verdicts are
    those of a run without it."""
    seen: list[tuple[int, int, str, int, int]] = []
    with_progress = _run(progress=lambda *a: seen.append(a))
    plain = _run()
    assert [r.verdict for r in with_progress.results] == [r.verdict for r in plain.results]
    n = with_progress.meta["distinct_problems"]
    assert sorted({s[0] for s in seen}) == list(range(n)) and all(s[1] == n for s in seen)
    assert all(s[3] >= 0 and s[4] >= 0 for s in seen)


def test_an_exhausted_total_budget_leaves_cells_unknown_never_certified():
    """With (almost) no time, cells the budget does not reach are unknown with the reason; nothing is certified
    that the full run does not certify."""
    res = _run(total_budget_s=1e-9)
    full = _run()
    for r, f in zip(res.results, full.results, strict=True):
        assert r.verdict in (f.verdict, Verdict.UNKNOWN)
        if r.verdict is Verdict.UNKNOWN and f.verdict is not Verdict.UNKNOWN:
            assert any("budget" in n for n in r.evidence["notes"])


def test_interrupt_gives_the_problems_decided_so_far():
    """SIGINT (KeyboardInterrupt) in the second problem: the first keeps its verdict, the rest are unknown."""
    full = _run()

    def stop(i: int, n: int, pid: str, done: int, to_go: int) -> None:
        if i == 1:
            raise KeyboardInterrupt

    with pytest.raises(CertifyInterrupted) as info:
        _run(progress=stop)
    part = info.value.partial
    assert part.meta["interrupted"] and part.meta["decided_problems"] == 1
    assert part.results[0].verdict == full.results[0].verdict
    assert all(r.verdict is Verdict.UNKNOWN and "interrupted" in r.reason for r in part.results[1:])

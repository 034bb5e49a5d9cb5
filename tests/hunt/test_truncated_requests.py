"""A hunted case is cut after its first violation; a lane-change request after the cut must go with the rest of
the run, or the stored file is rejected by its own replay ("request_at must be within the run")."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import pytest

from provesafe.hunt.counterexample import iter_files, load_counterexample
from provesafe.hunt.evaluation import Evaluation, truncated
from provesafe.hunt.terms import Case
from provesafe.params import load_params
from provesafe.sim.api import Scenario, VehicleSpec

ROOT = Path(__file__).resolve().parents[2]


def _case() -> Case:
    vehicles = (VehicleSpec("iv", Fraction(30), Fraction(0), lane=1, target_lane=0, request_at=114),
                VehicleSpec("hv", Fraction(20), Fraction(0), lane=0, target_lane=1, request_at=5),
                VehicleSpec("iv", Fraction(0), Fraction(0), lane=1))
    return Case("ml-fig5", load_params("paper"), Scenario("t", vehicles, 200))


def test_a_request_after_the_cut_is_dropped_with_its_target_lane() -> None:
    case = _case()
    ev = Evaluation(case, "reference", {}, {}, frozenset({"mpc-infeasible"}), first_step={"mpc-infeasible": 111})
    cut = truncated(case, ev, "mpc-infeasible").scenario
    assert 112 == cut.steps
    assert (None, None) == (cut.vehicles[0].target_lane, cut.vehicles[0].request_at)
    assert (1, 5) == (cut.vehicles[1].target_lane, cut.vehicles[1].request_at)  # within the run: kept
    assert case.scenario.vehicles[2] == cut.vehicles[2]


REPORT_FILES = sorted(p for p in (ROOT / "reports").glob("*/counterexamples*/**/*.json"))


@pytest.mark.parametrize("path", REPORT_FILES, ids=[p.relative_to(ROOT).as_posix() for p in REPORT_FILES])
def test_every_counterexample_a_committed_report_links_loads(path: Path) -> None:
    """Loading runs the file's validation (not the replay, which the slow suite and `provesafe replay` do)."""
    load_counterexample(path)


def test_the_committed_reports_hold_counterexample_files() -> None:
    assert REPORT_FILES, "no counterexample file under reports/: the test above would pass vacuously"
    assert {p.relative_to(ROOT / "reports").parts[0] for p in REPORT_FILES} >= {"lmk-paper"}

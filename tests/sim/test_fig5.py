"""Fig. 5 (Section IV): the short run completes its three lane changes safely; run_named; the CLI."""

from __future__ import annotations

import pytest

from provesafe.catalog import get_protocol
from provesafe.cli import main
from provesafe.params import load_params
from provesafe.sim import scenarios
from provesafe.sim.lanechange import audit_lane_changes

PROTOCOL = get_protocol("lmk")
PARAMS = load_params("paper")


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    out = tmp_path_factory.mktemp("fig5")
    return scenarios.run_named("fig5", PROTOCOL, PARAMS, None, short=True, out_dir=out), out


@pytest.mark.slow
def test_fig5_short_changes_three_lanes_without_violations(short):
    """Vehicles 4 (-1 -> 0), 0 (1 -> 0) and the HV 2 (0 -> 1) complete their lane changes; nothing is violated."""
    res, _ = short
    done = {(c["vehicle"], c["from"], c["to"]) for c in res.data["lane_changes"] if c["end_step"] is not None}
    assert {(4, -1, 0), (0, 1, 0), (2, 0, 1)} == done
    assert [] == res.data["violations"]
    assert [] == res.data["still_waiting"]


@pytest.mark.slow
def test_fig5_every_start_passes_the_monitor(short):
    """The independent re-check confirms (i)-(iv) / HV (i)-(ii) at every start, with T = v/a_min < 0."""
    res, _ = short
    audit = audit_lane_changes(res.trace, PROTOCOL, PARAMS)
    assert 3 == len(audit)
    assert all(c.holds for c in audit)
    assert all(c["T"] < 0 for c in res.data["lane_changes"] if c["cls"] == "iv")


@pytest.mark.slow
def test_fig5_lanes_end_where_targeted(short):
    """At the end vehicles 0 and 4 are in lane 0 and the HV in lane 1, all at their lane centres."""
    res, _ = short
    tr = res.trace
    assert [0, 1, 1, 0, 0, -1] == list(tr.lane[-1])
    assert [0.0, 3.7, 3.7, 0.0, 0.0, -3.7] == pytest.approx(list(tr.y[-1]))


@pytest.mark.slow
def test_run_named_returns_the_record_the_report_reads(short):
    """run_named gives a summary paragraph, the figures written, and JSON-ready data."""
    import json

    res, out = short
    assert res.summary.startswith("Fig. 5")
    assert 2 == len(res.figures)
    assert all((out / p.split("/")[-1]).exists() for p, _ in res.figures)
    json.dumps(res.to_dict())


def test_run_named_unknown_name():
    """An unknown scenario name is an UnknownName error."""
    from provesafe.errors import UnknownName

    with pytest.raises(UnknownName):
        scenarios.run_named("fig9", PROTOCOL, PARAMS)


@pytest.mark.slow
def test_cli_simulate_fig5_plot(tmp_path, capsys):
    """`provesafe simulate fig5 --short --plot FILE` writes the snapshots and the lane strip."""
    code = main(["simulate", "fig5", "--short", "--plot", str(tmp_path / "f5.png")])
    assert 0 == code
    assert (tmp_path / "f5.png").exists()
    assert (tmp_path / "f5-lanes.png").exists()
    assert "violations: 0" in capsys.readouterr().out


@pytest.mark.slow
def test_fig5_full_run():
    """The full 8 s run: the same three lane changes, no violation, fig4 and fig5 through run_named."""
    res = scenarios.run_named("fig5", PROTOCOL, PARAMS, None, short=False, out_dir=None)
    assert [] == res.figures
    assert 3 == len([c for c in res.data["lane_changes"] if c["end_step"] is not None])
    assert [] == res.data["violations"]
    res4 = scenarios.run_named("fig4", PROTOCOL, PARAMS, None, short=True, out_dir=None)
    assert 3 == len(res4.to_dict()["throughput"])

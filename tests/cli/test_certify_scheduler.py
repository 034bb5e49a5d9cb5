"""`provesafe certify --scheduler`: a Dask scheduler address from the command line."""

from __future__ import annotations

import json

import pytest

from provesafe.cli import main

ARGS = ["certify", "--claim", "prediction-sound", "--rule", "single.iv.follower-iv", "--interpretation", "default",
        "--cells", "4", "--depth", "2", "--no-crosscheck", "--format", "json"]


def _verdicts(text: str) -> list[tuple[str, str, str]]:
    doc = json.loads(text)
    return sorted((o["id"], o["verdict"], json.dumps(o.get("evidence", {}).get("cells"), sort_keys=True))
                  for o in doc["obligations"])


def test_scheduler_address_gives_the_local_verdicts(capsys: pytest.CaptureFixture[str]) -> None:
    """Certify on a running Dask scheduler (given by address) decides as the local run does."""
    from dask.distributed import LocalCluster

    assert 0 == main(ARGS)
    local = _verdicts(capsys.readouterr().out)
    with LocalCluster(n_workers=1, processes=False, threads_per_worker=1, dashboard_address=":0") as cluster:
        assert 0 == main([*ARGS, "--scheduler", cluster.scheduler_address])
        ran = cluster.scheduler.transition_counter  # tasks went through this scheduler
    assert ran > 0
    remote = _verdicts(capsys.readouterr().out)
    assert local and local == remote


def test_bad_scheduler_address_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    """An address no scheduler answers at exits 2 with one paragraph naming --scheduler."""
    assert 2 == main([*ARGS, "--scheduler", "not-an-address"])
    err = capsys.readouterr().err
    assert "--scheduler" in err and "not-an-address" in err and "Traceback" not in err

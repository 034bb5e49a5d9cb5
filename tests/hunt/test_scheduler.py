"""``provesafe hunt --scheduler``: one Dask task per property, the same results and files as the local hunt."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from provesafe.cli import main

VARIANT = Path(__file__).resolve().parents[1] / "fixtures" / "variants" / "hunt-broken-no-dmin.toml"
#: the variant without d_min breaks min-gap (a counterexample is confirmed and written); collision is searched too
ARGS = ["hunt", "--variant", str(VARIANT), "--kind", "pair", "--property", "min-gap", "--property", "collision",
        "--max-examples", "6", "--seed", "0", "--format", "json"]
#: a cheap hunt that finds nothing (one property, one corner and one Hypothesis example)
QUICK = ["hunt", "--variant", str(VARIANT), "--kind", "pair", "--property", "collision", "--max-examples", "1",
         "--seed", "0", "--format", "json"]
TIMES = {"seconds", "first_hit_seconds"}


def _without_times(d: Any, out: str) -> Any:
    if isinstance(d, dict):
        return {k: _without_times(v, out) for k, v in d.items() if k not in TIMES}
    if isinstance(d, list):
        return [_without_times(x, out) for x in d]
    return d.replace(out, "OUT") if isinstance(d, str) else d


def _hunt(capsys: pytest.CaptureFixture[str], out: Path, *extra: str, args: list[str] = ARGS
          ) -> tuple[int, Any, dict[str, bytes]]:
    code = main([*args, "--out", str(out), *extra])
    doc = _without_times(json.loads(capsys.readouterr().out), str(out))
    files = {p.relative_to(out).as_posix(): p.read_bytes() for p in sorted(out.rglob("*.json"))}
    return code, doc, files


def test_a_local_cluster_gives_the_local_search(capsys, tmp_path):
    from dask.distributed import LocalCluster

    code, local, _ = _hunt(capsys, tmp_path / "local", args=QUICK)
    with LocalCluster(n_workers=1, processes=False, threads_per_worker=1, dashboard_address=":0") as cluster:
        dcode, dask, _ = _hunt(capsys, tmp_path / "dask", "--scheduler", cluster.scheduler_address, args=QUICK)
        ran = cluster.scheduler.transition_counter
    assert ran > 0 and code == dcode == 0
    assert local["properties"]["collision"]["examples"] == 2 and local == dask


@pytest.mark.slow
def test_a_local_cluster_gives_the_local_hunt_and_files(capsys, tmp_path):
    from dask.distributed import LocalCluster

    code, local, local_files = _hunt(capsys, tmp_path / "local")
    with LocalCluster(n_workers=1, processes=False, threads_per_worker=1, dashboard_address=":0") as cluster:
        dcode, dask, dask_files = _hunt(capsys, tmp_path / "dask", "--scheduler", cluster.scheduler_address)
        ran = cluster.scheduler.transition_counter
    assert ran > 0
    assert code == dcode == 1  # a new min-gap violation, written by the calling process
    assert local["properties"]["min-gap"]["status"] == "new" and local["properties"]["collision"]["status"] == "none"
    assert local == dask
    assert len(local_files) == 1 and local_files == dask_files


def test_an_unreachable_scheduler_is_a_usage_error(capsys, tmp_path):
    code = main([*ARGS, "--out", str(tmp_path), "--scheduler", "not-an-address"])
    err = capsys.readouterr().err
    assert code == 2 and "--scheduler" in err and "Traceback" not in err

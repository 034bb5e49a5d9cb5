"""``report --grid --scheduler``: the sets reported on a Dask cluster give the same files as the local run."""

from __future__ import annotations

from pathlib import Path

import pytest

from provesafe.cli import main

from .test_grid import ARGS, grid_file


@pytest.fixture(autouse=True)
def _in_repo(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(Path(__file__).resolve().parents[2])


def _files(out: Path) -> dict[str, bytes]:
    """The deterministic files of a grid report (the set reports' verdicts and Markdown, the index)."""
    names = ["index.json", "index.md", "grid.json"]
    names += [f"{d.name}/{f}" for d in sorted(out.glob("lmk-*")) for f in ("verdicts.json", "report.md")]
    return {n: (out / n).read_bytes() for n in names}


def test_a_local_cluster_gives_the_local_grid_report(capsys, tmp_path):
    from dask.distributed import LocalCluster

    grid = grid_file(tmp_path)
    assert main([*ARGS, "--grid", grid, "--out", str(tmp_path / "local")]) == 1
    with LocalCluster(n_workers=1, processes=False, threads_per_worker=1, dashboard_address=":0") as cluster:
        assert main([*ARGS, "--grid", grid, "--out", str(tmp_path / "dask"), "--scheduler",
                     cluster.scheduler_address]) == 1
        ran = cluster.scheduler.transition_counter
    capsys.readouterr()
    assert ran > 0  # the sets went through the scheduler
    local, dask = _files(tmp_path / "local"), _files(tmp_path / "dask")
    assert len(local) == 7 and local == dask


@pytest.mark.slow
def test_two_local_workers_give_the_serial_grid_report(capsys, tmp_path):
    grid = grid_file(tmp_path)
    assert main([*ARGS, "--grid", grid, "--out", str(tmp_path / "one")]) == 1
    args = [a if a != "1" else "2" for a in ARGS]  # --workers 2: two sets side by side on spawned processes
    assert main([*args, "--grid", grid, "--out", str(tmp_path / "two")]) == 1
    capsys.readouterr()
    assert _files(tmp_path / "one") == _files(tmp_path / "two")


def test_an_unreachable_scheduler_is_a_usage_error(capsys, tmp_path):
    code = main([*ARGS, "--grid", grid_file(tmp_path), "--out", str(tmp_path / "o"), "--scheduler", "not-an-address"])
    err = capsys.readouterr().err
    assert code == 2 and "--scheduler" in err and "not-an-address" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()  # refused before anything is written

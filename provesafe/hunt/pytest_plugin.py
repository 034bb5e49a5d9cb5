"""A pytest plugin so that a user's CI hunts with ``pytest`` (entry point ``provesafe``).

It is harmless when not used: it only adds options, a marker and two fixtures, and imports nothing
heavy until a fixture is requested.

* ``--provesafe-hunt``: run the tests marked ``@pytest.mark.provesafe_hunt`` (they are skipped
  otherwise, so normal runs stay fast);
* ``--provesafe-max-examples N`` (default 50) and ``--provesafe-seed S`` (default 0): the bounded,
  deterministic budget of the ``provesafe_hunt`` fixture;
* fixture ``provesafe_hunt``: a function ``hunt(protocol="lmk", params="paper", **options) ->
  HuntResult`` with those defaults (``out_dir`` None unless given, so CI writes nothing by default);
* fixture ``provesafe_replay``: a function ``replay(directory) -> list[(path, ReplayResult)]``.

Example (a test module a user copies)::

    import pytest

    @pytest.mark.provesafe_hunt
    def test_no_new_counterexample(provesafe_hunt):
        result = provesafe_hunt("my-variant.toml", properties=["collision"])
        assert [] == [p.property for p in result.new_violations], result.text()

    def test_stored_counterexamples_still_fail(provesafe_replay):
        for path, outcome in provesafe_replay("counterexamples"):
            assert outcome.reproduces, path
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

MARKER = "provesafe_hunt"


def pytest_addoption(parser: Any) -> None:
    group = parser.getgroup("provesafe", "provesafe adversarial search")
    group.addoption("--provesafe-hunt", action="store_true", default=False,
                    help="run tests marked provesafe_hunt (bounded Hypothesis hunts for protocol violations)")
    group.addoption("--provesafe-max-examples", type=int, default=50, metavar="N",
                    help="examples per property for the provesafe_hunt fixture (default: 50)")
    group.addoption("--provesafe-seed", type=int, default=0, metavar="S",
                    help="seed for the provesafe_hunt fixture (default: 0)")


def pytest_configure(config: Any) -> None:
    config.addinivalue_line("markers", f"{MARKER}: a provesafe hunt; runs only with --provesafe-hunt")


def pytest_collection_modifyitems(config: Any, items: list[Any]) -> None:
    if config.getoption("--provesafe-hunt", default=False):
        return
    skip = pytest.mark.skip(reason="provesafe hunt: run with --provesafe-hunt")
    for item in items:
        if item.get_closest_marker(MARKER) is not None:
            item.add_marker(skip)


@pytest.fixture
def provesafe_hunt(request: Any) -> Callable[..., Any]:
    """``hunt(protocol="lmk", params="paper", **options)`` with the command-line budget."""
    config = request.config

    def run(protocol: Any = "lmk", params: Any = "paper", **options: Any) -> Any:
        from ..catalog import get_protocol
        from ..params import Params, load_params
        from .hunter import hunt

        proto = get_protocol(protocol) if isinstance(protocol, str) else protocol
        pars = load_params(params) if isinstance(params, str) else params
        options.setdefault("max_examples", config.getoption("--provesafe-max-examples", default=50))
        options.setdefault("seed", config.getoption("--provesafe-seed", default=0))
        options.setdefault("out_dir", None)
        assert isinstance(pars, (Params, list))
        return hunt(proto, pars, options.pop("interpretation", None), **options)

    return run


@pytest.fixture
def provesafe_replay() -> Callable[..., list[tuple[str, Any]]]:
    """``replay(directory)``: every counterexample file under it, replayed exactly."""

    def run(directory: Any = "counterexamples") -> list[tuple[str, Any]]:
        from .counterexample import iter_files, load_counterexample, replay

        return [(str(p), replay(load_counterexample(p), source=str(p))) for p in iter_files(directory)]

    return run

"""Engine 3: Hypothesis-driven adversarial search (``hunt``) and exact replay of counterexamples.

Names are imported lazily, so that ``provesafe.hunt.pytest_plugin`` (loaded by every pytest run
where provesafe is installed) stays cheap.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "Counterexample": "counterexample",
    "ReplayResult": "counterexample",
    "load_counterexample": "counterexample",
    "replay": "counterexample",
    "write_counterexample": "counterexample",
    "HuntResult": "outcome",
    "PropertyHunt": "outcome",
    "hunt": "hunter",
    "KINDS": "terms",
    "ScenarioSpace": "space",
    "random_search": "random_search",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        module = importlib.import_module(f".{_EXPORTS[name]}", __name__)
        return getattr(module, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

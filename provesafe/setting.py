"""A ``Setting``: one protocol, one parameter set and one reading of every ambiguity, resolved once.

Every engine works in a setting. The setting resolves each ambiguity of ``interpretations.AMBIGUITIES``
once (defaults included), so no engine asks a reading again, and it owns the compiled forms the engines
build from the claims (MPC models, the HV rule, the lane-change evaluators, thresholds): they are kept
per setting and keyed by *content* -- the protocol's hash, the parameter values, the readings -- never by
object identity. ``Setting.of`` returns the same setting (and so the same compiled forms) for equal
content, in any order of calls, so a run gives the same result whatever ran before it in the process.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable, Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar

from .interpretations import AMBIGUITIES, Interpretation
from .params import Params
from .protocol import Protocol

T = TypeVar("T")

REGISTRY_SIZE = 64
"""Settings kept alive by ``Setting.of`` (least recently used dropped first)."""


@dataclass(frozen=True, eq=False)
class Setting:
    """(protocol, params, reading) with every ambiguity resolved and a cache of compiled forms.

    readings: ambiguity -> chosen option, for every ambiguity (defaults filled in); key: the content key
    (protocol hash, params, readings). Two settings with equal keys compute the same things.
    """

    protocol: Protocol
    params: Params
    readings: Mapping[str, str]
    key: tuple[Any, ...]
    _compiled: dict[Hashable, Any] = field(default_factory=dict, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    @classmethod
    def of(cls, protocol: Protocol, params: Params, interp: Interpretation | None = None) -> Setting:
        """The setting of *protocol*, *params* and *interp* (None: every default); shared for equal content."""
        interp = interp or Interpretation()
        readings = {a: interp.get(a) for a in sorted(AMBIGUITIES)}
        key = (protocol.hash(), params, tuple(readings.items()))
        with _REGISTRY_LOCK:
            hit = _REGISTRY.get(key)
            if hit is not None:
                _REGISTRY.move_to_end(key)
                return hit
            setting = cls(protocol, params, readings, key)
            _REGISTRY[key] = setting
            while len(_REGISTRY) > REGISTRY_SIZE:
                _REGISTRY.popitem(last=False)
            return setting

    def reading(self, ambiguity: str) -> str:
        """The option chosen for *ambiguity* (resolved when the setting was made)."""
        return self.readings[ambiguity]

    @property
    def interpretation(self) -> Interpretation:
        """The full reading as an ``Interpretation`` (every ambiguity explicit)."""
        return Interpretation(dict(self.readings))

    def compiled(self, kind: str, *args: Hashable, build: Callable[[], T]) -> T:
        """The compiled form ``(kind, *args)`` of this setting, built once by *build* (thread-safe)."""
        key = (kind, *args)
        got = self._compiled.get(key, _MISSING)
        if got is _MISSING:
            value = build()
            with self._lock:
                got = self._compiled.setdefault(key, value)
        return got  # type: ignore[no-any-return]


_MISSING = object()
_REGISTRY: OrderedDict[tuple[Any, ...], Setting] = OrderedDict()
_REGISTRY_LOCK = threading.Lock()


def clear_settings() -> None:
    """Forget every shared setting (and its compiled forms): tests of reproducibility use it."""
    with _REGISTRY_LOCK:
        _REGISTRY.clear()

"""Content-keyed memo of the pure claim and expression builders (speed only).

``cached(fn, protocol, key, interp, *args)`` returns ``fn(protocol, key, interp, *args)`` (a builder of
sympy expressions or claims from ``provesafe.claims`` or the protocol), remembered by *content*:

* the protocol by its definition hash (``Protocol.hash()``, the sha256 of its canonical form: every
  distance, rule, prediction and condition), never by object identity: two protocol objects with the
  same definition share results, an edited variant never sees a stale one. The hash is stored on the
  (frozen) protocol object itself the first time it is asked for;
* the reading by the ambiguities the builder actually read: while the builder runs, the interpretation
  it was given records every ``get``; a later call whose interpretation gives the same options for all of
  those ambiguities gets the remembered result (a pure builder that reads the same values follows the
  same path and builds the same expression). Any other look at the reading (its ``choices`` mapping,
  e.g. to copy it, its name or label, equality) counts as reading *every* ambiguity, so such a result is
  shared only with the identical full reading.

Results are shared: callers must not mutate them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, TypeVar

from .interpretations import AMBIGUITIES, Interpretation
from .protocol import Protocol

T = TypeVar("T")

_LIMIT = 20000
_CALLS: dict[tuple[Any, ...], list[tuple[tuple[tuple[str, str], ...], Any]]] = {}
_HASH_ATTR = "_provesafe_definition_hash"


def protocol_key(protocol: Protocol) -> str:
    """The protocol's definition hash (``Protocol.hash()``), computed once per protocol object."""
    got = protocol.__dict__.get(_HASH_ATTR)
    if got is None:
        got = protocol.hash()
        object.__setattr__(protocol, _HASH_ATTR, got)
    return str(got)


class _Recording(Interpretation):
    """An interpretation that records which ambiguities were read, and their options."""

    def __init__(self, base: Interpretation) -> None:  # no dataclass __init__: ``choices`` is a property here
        object.__setattr__(self, "_base", dict(base.choices))
        object.__setattr__(self, "reads", {})
        object.__setattr__(self, "read_all", False)

    @property  # type: ignore[override]
    def choices(self) -> Mapping[str, str]:
        object.__setattr__(self, "read_all", True)
        return self._base  # type: ignore[attr-defined,no-any-return]

    def get(self, ambiguity: str) -> str:
        value = self._base.get(ambiguity, AMBIGUITIES[ambiguity].default)  # type: ignore[attr-defined]
        self.reads[ambiguity] = value  # type: ignore[attr-defined]
        return str(value)


def _freeze(x: Any) -> Any:
    if isinstance(x, list):
        return ("list", tuple(_freeze(y) for y in x))
    if isinstance(x, dict):
        return ("dict", tuple(sorted((k, _freeze(v)) for k, v in x.items())))
    return x


def cached(fn: Callable[..., T], protocol: Protocol, key: str, interp: Interpretation | None, *args: Any,
           **kw: Any) -> T:
    """``fn(protocol, key, interp, *args, **kw)``, remembered by content (see the module docstring)."""
    base = interp or Interpretation()
    k = (fn.__module__, fn.__qualname__, protocol_key(protocol), key, _freeze(args), _freeze(kw))
    entries = _CALLS.get(k)
    if entries is not None:
        for reads, result in entries:
            if all(base.get(a) == v for a, v in reads):
                return result  # type: ignore[no-any-return]
    recording = _Recording(base)
    result = fn(protocol, key, recording, *args, **kw)
    if recording.read_all:  # type: ignore[attr-defined]
        reads = tuple((a, base.get(a)) for a in sorted(AMBIGUITIES))
    else:
        reads = tuple(sorted(recording.reads.items()))  # type: ignore[attr-defined]
    if len(_CALLS) > _LIMIT:
        _CALLS.clear()
    _CALLS.setdefault(k, []).append((reads, result))
    return result

"""Resolve a protocol by name: a built-in protocol id (``lmk``), a shipped variant name, or a variant file path.

Sits above ``protocols`` (the built-in protocol and the shipped files) and ``variant`` (variant files ->
``Protocol``), so neither needs the other's name resolution at import time.
"""

from __future__ import annotations

from pathlib import Path

from .errors import UnknownName, did_you_mean
from .protocol import Protocol
from .protocols import BUILTIN, shipped_variants
from .variant import load_variant


def get_protocol(name: str) -> Protocol:
    """A built-in protocol id (``lmk``), a shipped variant name, or a variant file path."""
    if name in BUILTIN:
        return BUILTIN[name]()
    shipped = shipped_variants()
    if name in shipped:
        return load_variant(shipped[name])
    if name.endswith(".toml") or "/" in name or Path(name).exists():
        return load_variant(name)
    raise UnknownName(f"{name!r} is neither a built-in protocol, a shipped variant nor a file", field="protocol",
                      value=name, hint=did_you_mean(name, list(BUILTIN) + list(shipped)))

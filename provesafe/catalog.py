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
    if not isinstance(name, str) or not name.strip() or len(name) > 4096 or "\x00" in name:
        raise UnknownName("is not a protocol id, a shipped variant name or a variant file", field="protocol",
                          value=name if isinstance(name, str) and len(name) <= 200 else type(name).__name__,
                          hint=did_you_mean(str(name)[:64], list(BUILTIN) + list(shipped_variants())))
    if name in BUILTIN:
        return BUILTIN[name]()
    shipped = shipped_variants()
    if name in shipped:
        return load_variant(shipped[name])
    if name.endswith(".toml") or "/" in name or _exists(name):
        return load_variant(name)
    raise UnknownName(f"{name!r} is neither a built-in protocol, a shipped variant nor a file", field="protocol",
                      value=name, hint=did_you_mean(name, list(BUILTIN) + list(shipped)))


def _exists(name: str) -> bool:
    try:
        return Path(name).exists()
    except (OSError, ValueError):  # a name too long for the file system, etc.
        return False

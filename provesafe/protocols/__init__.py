"""Built-in protocols (the paper's ``lmk``) and the shipped example variants."""

from __future__ import annotations

from pathlib import Path

from ..errors import UnknownName, did_you_mean
from ..protocol import Protocol
from .lmk import lmk

BUILTIN = {"lmk": lmk}
VARIANTS_DIR = Path(__file__).resolve().parent.parent / "data" / "variants"


def shipped_variants() -> dict[str, Path]:
    """Variant files shipped with provesafe, by name (file stem)."""
    return {p.stem: p for p in sorted(VARIANTS_DIR.glob("*.toml"))}


def get_protocol(name: str) -> Protocol:
    """A built-in protocol id (``lmk``), a shipped variant name, or a variant file path."""
    if name in BUILTIN:
        return BUILTIN[name]()
    from ..variant import load_variant

    shipped = shipped_variants()
    if name in shipped:
        return load_variant(shipped[name])
    if name.endswith(".toml") or "/" in name or Path(name).exists():
        return load_variant(name)
    raise UnknownName(f"{name!r} is neither a built-in protocol, a shipped variant nor a file", field="protocol",
                      value=name, hint=did_you_mean(name, list(BUILTIN) + list(shipped)))

"""Built-in protocols (the paper's ``lmk``) and the shipped example variants."""

from __future__ import annotations

from pathlib import Path

from .lmk import lmk

BUILTIN = {"lmk": lmk}
VARIANTS_DIR = Path(__file__).resolve().parent.parent / "data" / "variants"


def shipped_variants() -> dict[str, Path]:
    """Variant files shipped with provesafe, by name (file stem)."""
    return {p.stem: p for p in sorted(VARIANTS_DIR.glob("*.toml"))}

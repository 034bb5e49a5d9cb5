"""Every error provesafe raises on purpose, in one place.

Each error carries the *field* it concerns, the offending *value* and a *hint* saying what
to do, so the CLI can print one clear paragraph and exit with the error's exit code.
"""

from __future__ import annotations

from typing import Any

EXIT_OK = 0
EXIT_REFUTED = 1
EXIT_BAD_INPUT = 2
EXIT_UNDECIDED = 3


class ProvesafeError(Exception):
    """Base class: a problem provesafe can explain to its user."""

    exit_code = EXIT_BAD_INPUT

    def __init__(self, message: str, *, source: str | None = None, field: str | None = None,
                 value: Any = None, hint: str | None = None) -> None:
        self.message = message
        self.source = source
        self.field = field
        self.value = value
        self.hint = hint
        super().__init__(self.paragraph())

    def paragraph(self) -> str:
        """The whole explanation as one paragraph (no traceback)."""
        parts = []
        where = []
        if self.source:
            where.append(f"{self.kind} {self.source!r}")
        if self.field:
            shown = _shown(self.value) if self.value is not None else ""
            where.append(f"key {self.field}" + (f" = {_clip(shown)}" if shown else ""))
        if where:
            parts.append(", ".join(where) + ":")
        parts.append(self.message)
        text = " ".join(parts)
        if self.hint:
            text = text.rstrip(".") + ". " + self.hint
        return text

    kind = "input"


def _shown(value: Any) -> str:
    """repr of a value for a message, safe for any value (a huge integer cannot be converted to text)."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 1000:
        return f"<an integer of about {int(value.bit_length() * 0.30103)} digits>"
    try:
        return repr(value)
    except (ValueError, RecursionError):
        return f"<a {type(value).__name__} that cannot be shown>"


def _clip(text: str, limit: int = 120) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


class InvalidParams(ProvesafeError):
    """A params or grid file, or a parameter value, is not acceptable."""

    kind = "params file"


class InvalidVariant(ProvesafeError):
    """A variant file is not acceptable."""

    kind = "variant file"


class UnsafeExpression(ProvesafeError):
    """An expression text uses something the whitelist parser does not allow."""

    kind = "expression"


class DimensionError(ProvesafeError):
    """An expression is not dimensionally consistent (e.g. a distance that is not a length)."""

    kind = "expression"


class InvalidCounterexample(ProvesafeError):
    """A counterexample file does not match the schema."""

    kind = "counterexample file"


class InvalidCertificate(ProvesafeError):
    """A certificate file does not match the schema."""

    kind = "certificate file"


class UsageError(ProvesafeError):
    """A command-line flag or argument is not acceptable."""

    kind = "argument"


class UnknownName(ProvesafeError):
    """A protocol, interpretation, obligation or scenario name is not known."""

    kind = "name"


def closest(name: str, options: list[str] | tuple[str, ...] | set[str]) -> str | None:
    """The closest valid name to *name*, for 'did you mean' hints (None if nothing is close)."""
    import difflib

    found = difflib.get_close_matches(name, sorted(options), n=1, cutoff=0.5)
    return found[0] if found else None


def did_you_mean(name: str, options: list[str] | tuple[str, ...] | set[str]) -> str:
    """A hint sentence listing the valid names, with the closest one first."""
    best = closest(name, options)
    valid = ", ".join(sorted(options))
    if best:
        return f"Did you mean {best!r}? Valid names: {valid}."
    return f"Valid names: {valid}."

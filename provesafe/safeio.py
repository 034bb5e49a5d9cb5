"""Safe reading of user files and numbers, and safe writing of results.

Every file a user hands provesafe is hostile until checked: this module bounds what parsing may cost
before any engine sees a value.

* ``load_json(path, ...)``: size-limited, no integer literal over ``MAX_INT_DIGITS`` digits, no NaN/Infinity
  literals, no key twice in one object (json would keep the last one silently), nesting at most
  ``MAX_JSON_DEPTH`` levels; any problem is the caller's error class naming the file.
* ``decimal_ok`` / ``rational_text``: digit counts and decimal exponents bounded (``1e999999999`` would
  otherwise build a billion-digit integer and hang).
* ``safe_component(name)``: a name that becomes one file-name component (no ``.``/``..``, no separators).
* ``writable_dir`` / ``writable_file``: checked before the work starts, so a wrong path never loses a result.
* ``replace_atomic``: write a file through a temporary sibling (readers see the old or the whole new file).
"""

from __future__ import annotations

import contextlib
import decimal
import gzip
import io
import json
import os
import re
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from .errors import ProvesafeError, UsageError

MAX_INT_DIGITS = 400
"""Largest integer literal accepted in a JSON file [digits] (exact "p/q" text has its own limit)."""
MAX_JSON_DEPTH = 64
"""Deepest nesting of arrays/objects accepted in a JSON file (provesafe's own files need fewer than 10)."""
MAX_DIGITS = 60
"""Most significant digits of a decimal number in a params, grid or variant file."""
MAX_EXPONENT = 60
"""Largest |decimal exponent| of such a number (1e60 and 1e-60 are far outside every sane parameter range)."""
MAX_RATIONAL_DIGITS = 400
"""Most digits of the numerator or the denominator of an exact "p/q" text in a provesafe JSON file."""

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,63}$")


# -- numbers -------------------------------------------------------------------------------------------
def decimal_problem(value: decimal.Decimal) -> str | None:
    """Why a Decimal is not an acceptable exact number (None: it is): non-finite, too many digits, or a
    decimal exponent beyond ``MAX_EXPONENT``."""
    if not value.is_finite():
        return "must be a finite number"
    digits = value.as_tuple().digits
    if len(digits) > MAX_DIGITS:
        return f"has more than {MAX_DIGITS} significant digits"
    magnitude = value.adjusted() if any(digits) else 0
    if abs(magnitude) > MAX_EXPONENT:
        return f"has a decimal exponent beyond +-{MAX_EXPONENT} (the number is far outside every sane range)"
    return None


def int_problem(value: int, digits: int = MAX_DIGITS) -> str | None:
    """Why an integer is too large to accept (None: it is fine)."""
    # bit_length avoids converting a huge integer to text (which is itself limited to 4300 digits)
    if value.bit_length() > digits * 3.33 + 4:
        return f"has more than {digits} digits"
    return None


_RATIONAL = re.compile(r"^\s*(-?)(\d+)(?:/(\d+))?\s*$")


def rational_text(text: str, *, digits: int = MAX_RATIONAL_DIGITS) -> tuple[int, int] | None:
    """(numerator, denominator) of ``"p/q"`` or ``"p"`` text with at most *digits* digits each; None when the
    text is not of that form, is too long, or has a zero denominator."""
    if not isinstance(text, str) or len(text) > 2 * digits + 8:
        return None
    m = _RATIONAL.match(text)
    if m is None or len(m[2]) > digits or (m[3] is not None and len(m[3]) > digits):
        return None
    num = int(m[2]) * (-1 if m[1] else 1)
    den = int(m[3]) if m[3] is not None else 1
    if den == 0:
        return None
    return num, den


_LONG_INT = re.compile(r"^\s*([A-Za-z0-9_.\"'-]+)\s*=\s*[-+]?[0-9_]{1000,}", re.MULTILINE)


def long_integer_key(text: str) -> str | None:
    """The key of a TOML line holding an integer literal too long for Python's int() (>= 4300 digits), for an
    error message that names it."""
    m = _LONG_INT.search(text)
    return None if m is None else m[1].strip("\"'")


# -- JSON -------------------------------------------------------------------------------------------------
class _JSONLimit(Exception):
    pass


def _parse_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        raise _JSONLimit(f"an integer literal has more than {MAX_INT_DIGITS} digits")
    return int(text)


def _parse_float(text: str) -> float:
    value = float(text)
    if value != value or value in (float("inf"), float("-inf")):
        raise _JSONLimit(f"the number {text[:40]} is outside the range of a float")
    return value


def _parse_constant(text: str) -> Any:
    raise _JSONLimit(f"{text} is not a JSON number")


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:  # json would silently keep the last one
            raise _JSONLimit(f"the key {k[:60]!r} appears twice in one object")
        out[k] = v
    return out


def json_depth(data: Any) -> int:
    """The nesting depth of parsed JSON (iterative: a deep value cannot exhaust the stack)."""
    deepest = 0
    stack: list[tuple[Any, int]] = [(data, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict):
            deepest = max(deepest, depth)
            stack.extend((v, depth + 1) for v in item.values())
        elif isinstance(item, list):
            deepest = max(deepest, depth)
            stack.extend((v, depth + 1) for v in item)
    return deepest


def parse_json(text: str, fail: Callable[[str], ProvesafeError], *, max_depth: int = MAX_JSON_DEPTH) -> Any:
    """Parse JSON text with the limits of this module; ``fail(message)`` builds the error to raise."""
    try:
        data = json.loads(text, parse_int=_parse_int, parse_float=_parse_float, parse_constant=_parse_constant,
                          object_pairs_hook=_no_duplicates)
    except _JSONLimit as exc:
        raise fail(f"is not acceptable JSON: {exc}") from None
    except RecursionError:
        raise fail(f"is not acceptable JSON: arrays/objects are nested deeper than {max_depth} levels") from None
    except json.JSONDecodeError as exc:
        raise fail(f"is not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from None
    except ValueError as exc:  # e.g. an integer too long for int()
        raise fail(f"is not acceptable JSON ({exc.__class__.__name__})") from None
    if json_depth(data) > max_depth:
        raise fail(f"is not acceptable JSON: arrays/objects are nested deeper than {max_depth} levels")
    return data


def load_json(path: str | Path, fail: Callable[[str], ProvesafeError], *, max_bytes: int,
              max_depth: int = MAX_JSON_DEPTH) -> Any:
    """Read and parse a JSON file (at most *max_bytes*) with the limits of this module."""
    p = Path(path)
    try:
        size = p.stat().st_size
    except FileNotFoundError:
        raise fail("the file does not exist") from None
    except OSError as exc:
        raise fail(f"the file cannot be read ({exc.__class__.__name__})") from None
    if p.is_dir():
        raise fail("is a folder, not a file")
    if size > max_bytes:
        raise fail(f"the file is larger than {max_bytes / 1e6:g} MB")
    try:
        raw = p.read_bytes()
        if raw[:2] == b"\x1f\x8b":  # gzip (reports write their certificates compressed): bounded decompression
            with gzip.GzipFile(fileobj=io.BytesIO(raw)) as fh:
                raw = fh.read(max_bytes + 1)
            if len(raw) > max_bytes:
                raise fail(f"the file decompresses to more than {max_bytes / 1e6:g} MB")
        text = raw.decode("utf-8")
    except (OSError, EOFError, UnicodeDecodeError) as exc:
        raise fail(f"the file cannot be read ({exc.__class__.__name__})") from None
    return parse_json(text, fail, max_depth=max_depth)


# -- names and paths --------------------------------------------------------------------------------
def safe_component(name: Any) -> bool:
    """True when *name* can be used as one file-name component: 1-64 letters, digits, ``_ - .``, starting
    with a letter or digit (so never ``.``, ``..``, a hidden name or a path with separators)."""
    return isinstance(name, str) and bool(_NAME.match(name)) and ".." not in name


def require_component(name: Any, *, what: str, field: str) -> str:
    """*name* if it is a safe file-name component, else a UsageError naming *field*."""
    if not safe_component(name):
        raise UsageError(f"{what} {name!r} cannot be used in a file name: use 1-64 letters, digits, '_', '-' or "
                         "'.', starting with a letter or digit (no '..', no '/')", field=field, value=name)
    return str(name)


def _probe(folder: Path, field: str, value: str) -> None:
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".provesafe-write-test-")
    except OSError as exc:
        raise UsageError(f"cannot write into {str(folder)!r} ({exc.strerror or exc.__class__.__name__})",
                         field=field, value=value, hint="Give a folder you can write to.") from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(tmp)


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists():
        if p.parent == p:
            break
        p = p.parent
    return p


def writable_dir(path: str | Path, *, field: str) -> Path:
    """Check that *path* is (or can become) a folder provesafe can write into, without creating it.

    Raises UsageError naming *field* when it is a file, or when neither it nor its nearest existing parent
    is writable. Called before any work starts, so a wrong --out never loses a computed result.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise UsageError("is a file, not a folder", field=field, value=str(path),
                         hint="Give the path of a folder (it is created when missing).")
    base = _nearest_existing(p)
    if not base.is_dir():
        raise UsageError(f"cannot create a folder under {str(base)!r}: it is a file", field=field, value=str(path))
    _probe(base, field, str(path))
    return p


def writable_file(path: str | Path, *, field: str, suffixes: tuple[str, ...] = ()) -> Path:
    """Check that the file *path* can be written (its folder exists or can be created, it is not a folder)."""
    p = Path(path)
    if p.is_dir():
        raise UsageError("is a folder, not a file name", field=field, value=str(path),
                         hint="Give a file name, e.g. out/figure.png.")
    if suffixes and p.suffix.lower() not in suffixes:
        raise UsageError(f"must end with {' or '.join(suffixes)}", field=field, value=str(path))
    writable_dir(p.parent if str(p.parent) else Path("."), field=field)
    return p


@contextlib.contextmanager
def replace_atomic(path: str | Path) -> Iterator[Path]:
    """A temporary sibling of *path* (same suffix) to write to; moved over *path* when the block ends
    without error, removed otherwise. For writers that take a file name (matplotlib, numpy)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp" + path.suffix)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


__all__ = ["MAX_DIGITS", "MAX_EXPONENT", "MAX_INT_DIGITS", "MAX_JSON_DEPTH", "MAX_RATIONAL_DIGITS",
           "decimal_problem", "int_problem", "json_depth", "load_json", "parse_json", "rational_text",
           "replace_atomic", "require_component", "safe_component", "writable_dir", "writable_file"]

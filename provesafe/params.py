"""Parameters of the paper's model: ``Params``, ``VehicleClass``, TOML loading, validation, grids.

Every number is kept exact (``fractions.Fraction``): TOML floats are read through their decimal
text (``0.01`` is exactly 1/100), and ``"p/q"`` strings are accepted. Units are SI.
"""

from __future__ import annotations

import decimal
import itertools
import re
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from fractions import Fraction
from pathlib import Path
from typing import Any

import sympy as sp

from .errors import InvalidParams, did_you_mean
from .safeio import MAX_DIGITS, MAX_RATIONAL_DIGITS, decimal_problem, int_problem, long_integer_key, safe_component
from .vocabulary import SYM

_RATIONAL_TEXT = re.compile(r"^\s*[-+]?\d+(\.\d+)?([eE][-+]?\d+)?(\s*/\s*\d+)?\s*$")

TOP_KEYS = ("name", "description", "h", "d_min", "horizon", "lane_width", "vehicle_length", "iv", "hv")
CLASS_KEYS = ("a_min", "a_max", "v_max")
REQUIRED_TOP = ("h", "d_min", "horizon", "lane_width", "iv", "hv")
HINT = "See docs/formats.md#params."
MAX_TOML_BYTES = 200_000


@dataclass(frozen=True)
class VehicleClass:
    """Capabilities of one class of vehicle (IV or HV), Section II.

    a_min: most rapid deceleration, negative [m/s^2]; a_max: maximal acceleration [m/s^2];
    v_max: maximal speed [m/s].
    """

    a_min: Fraction
    a_max: Fraction
    v_max: Fraction


@dataclass(frozen=True)
class Params:
    """One parameter set of the model (Section IV gives the paper's values).

    h: sampling period [s]; d_min: minimal gap [m]; horizon: MPC horizon N [slots];
    lane_width: W_l [m]; iv / hv: the two vehicle classes; vehicle_length: optional length [m]
    used only by the ``safe=length`` interpretation.
    """

    name: str
    h: Fraction
    d_min: Fraction
    horizon: int
    lane_width: Fraction
    iv: VehicleClass
    hv: VehicleClass
    vehicle_length: Fraction | None = None
    description: str = ""
    source: str | None = field(default=None, compare=False)

    @property
    def a_i(self) -> Fraction:
        """Most rapid deceleration of an IV [m/s^2]."""
        return self.iv.a_min

    @property
    def a_h(self) -> Fraction:
        """Most rapid deceleration of an HV [m/s^2]."""
        return self.hv.a_min

    def decel(self, name: str) -> Fraction:
        """The deceleration [m/s^2] a rule row names (``Rule.a``: ``'a_i'`` = a^i_min, ``'a_h'`` = a^h_min)."""
        if name == "a_i":
            return self.a_i
        if name == "a_h":
            return self.a_h
        raise ValueError(f"{name!r} is not a deceleration name (a_i or a_h)")

    def vehicle(self, cls: str) -> VehicleClass:
        """The class ``'iv'`` or ``'hv'``."""
        if cls == "iv":
            return self.iv
        if cls == "hv":
            return self.hv
        raise InvalidParams(f"unknown vehicle class {cls!r}", field="class", value=cls,
                            hint="Use 'iv' or 'hv'.")

    def values(self, cls: str = "iv") -> dict[str, Fraction]:
        """Parameter values by vocabulary name, for a vehicle of class *cls* (a_max, v_max)."""
        vc = self.vehicle(cls)
        return {"a_i": self.a_i, "a_h": self.a_h, "a_max": vc.a_max, "v_max": vc.v_max,
                "h": self.h, "d_min": self.d_min, "W": self.lane_width}

    def subs(self, cls: str = "iv") -> dict[sp.Symbol, sp.Rational]:
        """A sympy substitution of every parameter symbol by its exact value."""
        return {SYM[k]: sp.Rational(v.numerator, v.denominator) for k, v in self.values(cls).items()}

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict; exact values as ``"p/q"`` strings."""
        d: dict[str, Any] = {"name": self.name, "h": fstr(self.h), "d_min": fstr(self.d_min),
                             "horizon": self.horizon, "lane_width": fstr(self.lane_width)}
        if self.vehicle_length is not None:
            d["vehicle_length"] = fstr(self.vehicle_length)
        for cls in ("iv", "hv"):
            vc = self.vehicle(cls)
            d[cls] = {"a_min": fstr(vc.a_min), "a_max": fstr(vc.a_max), "v_max": fstr(vc.v_max)}
        return d

    def with_(self, **changes: Any) -> Params:
        """A copy with some fields changed (validated again)."""
        p = replace(self, **changes)
        validate(p)
        return p


def fstr(x: Fraction | int) -> str:
    """An exact value as text: ``"3"`` or ``"1/100"``."""
    x = Fraction(x)
    return str(x.numerator) if x.denominator == 1 else f"{x.numerator}/{x.denominator}"


def parse_rational(value: Any, *, field: str, source: str | None) -> Fraction:
    """An exact number from a TOML value (int, decimal, or a ``"p/q"`` string).

    Sizes are bounded before any arithmetic (``safeio.MAX_DIGITS`` digits, decimal exponents within
    +-``safeio.MAX_EXPONENT``): ``1e999999999`` would otherwise build a billion-digit integer and hang.
    """
    if isinstance(value, bool):
        raise InvalidParams("must be a number, not a boolean", source=source, field=field, value=value,
                            hint=HINT)
    if isinstance(value, int):
        problem = int_problem(value)
        if problem:
            raise InvalidParams(problem, source=source, field=field, value=_short(value), hint=HINT)
        return Fraction(value)
    if isinstance(value, decimal.Decimal):
        problem = decimal_problem(value)
        if problem:
            raise InvalidParams(problem, source=source, field=field, value=_short(value), hint=HINT)
        return Fraction(value)
    if isinstance(value, float):  # only from callers that bypass TOML
        if value != value or value in (float("inf"), float("-inf")):
            raise InvalidParams("must be a finite number", source=source, field=field, value=value, hint=HINT)
        return parse_rational(decimal.Decimal(repr(value)), field=field, source=source)
    if isinstance(value, Fraction):
        for part in (value.numerator, value.denominator):
            problem = int_problem(part, MAX_RATIONAL_DIGITS)
            if problem:
                raise InvalidParams(f"the exact value {problem}", source=source, field=field, value=None,
                                    hint=HINT)
        return value
    if isinstance(value, str) and len(value) <= 2 * MAX_DIGITS + 20 and _RATIONAL_TEXT.match(value):
        try:
            text = value.replace(" ", "")
            if "/" in text:
                num, den = text.split("/")
                q = parse_rational(decimal.Decimal(den), field=field, source=source)
                if q == 0:
                    raise ZeroDivisionError
                return parse_rational(decimal.Decimal(num), field=field, source=source) / q
            return parse_rational(decimal.Decimal(text), field=field, source=source)
        except (ZeroDivisionError, decimal.InvalidOperation, ValueError):
            pass
    raise InvalidParams("must be a finite number (e.g. 0.01, 2, or \"1/100\")", source=source, field=field,
                        value=_short(value), hint=HINT)


def _short(value: Any) -> Any:
    """A value for an error message without converting a huge number to text."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 400:
        return f"<an integer of about {int(value.bit_length() * 0.30103)} digits>"
    if isinstance(value, decimal.Decimal) and value.is_finite() and len(value.as_tuple().digits) > 60:
        return f"<a number of {len(value.as_tuple().digits)} digits>"
    if isinstance(value, decimal.Decimal):
        return str(value)
    return value


def _check_keys(table: Mapping[str, Any], valid: Iterable[str], *, prefix: str, source: str | None) -> None:
    valid = tuple(valid)
    for key in table:
        if key not in valid:
            name = f"{prefix}{key}"
            raise InvalidParams("is not a known key", source=source, field=name, value=None,
                                hint=did_you_mean(key, valid))


RANGES: dict[str, tuple[Fraction, Fraction, bool, str]] = {
    # key: (lower, upper, lower bound excluded, why); every bound is a sanity bound, far from any real vehicle
    "h": (Fraction(1, 10**6), Fraction(10), False,
          "a sampling period below 1 microsecond makes exact rationals explode and the MPC horizon shorter than "
          "any actuator; above 10 s the sampled model is no longer a controller"),
    "d_min": (Fraction(0), Fraction(1000), False, "a minimal gap beyond 1 km is not a following distance"),
    "lane_width": (Fraction(0), Fraction(100), True, "a lane is narrower than 100 m"),
    "vehicle_length": (Fraction(0), Fraction(100), False, "a vehicle is shorter than 100 m"),
    "a_min": (Fraction(-100), Fraction(0), False,
              "braking harder than 100 m/s^2 (about 10 g) is beyond any road vehicle"),
    "a_max": (Fraction(0), Fraction(100), True, "accelerating faster than 100 m/s^2 is beyond any road vehicle"),
    "v_max": (Fraction(0), Fraction(1000), True, "1000 m/s is three times the speed of sound"),
}
"""Sane parameter ranges (docs/formats.md#params): values outside are rejected at parse time with the reason,
so that no engine meets a value that overflows a float or makes exact arithmetic crawl."""


def _in_range(value: Fraction, key: str, field: str, src: str | None) -> None:
    lo, hi, open_lo, why = RANGES[key]
    if value > hi or value < lo or (open_lo and value == lo):
        shown = f"({fstr(lo)}, {fstr(hi)}]" if open_lo else f"[{fstr(lo)}, {fstr(hi)}]"
        raise InvalidParams(f"is outside the sane range {shown} ({why})", source=src, field=field,
                            value=_value_text(value), hint=HINT)


def _value_text(x: Fraction) -> str:
    text = fstr(x)
    return text if len(text) <= 40 else f"{float(x):.6g}"


def validate(p: Params) -> None:
    """Physical sanity of a parameter set (raises InvalidParams naming the key)."""
    src = p.source
    if not safe_component(p.name):
        raise InvalidParams("must be a short name of letters, digits, '_', '-' or '.', starting with a letter or "
                            "digit, without '..' (it becomes part of file names)", source=src, field="name",
                            value=p.name, hint=HINT)
    if p.h <= 0:
        raise InvalidParams("the sampling period must be positive (s), e.g. h = 0.01", source=src, field="h",
                            value=_value_text(p.h))
    _in_range(p.h, "h", "h", src)
    if p.d_min < 0:
        raise InvalidParams("the minimal gap must be >= 0 (m), e.g. d_min = 2", source=src, field="d_min",
                            value=_value_text(p.d_min))
    _in_range(p.d_min, "d_min", "d_min", src)
    if p.horizon < 1 or p.horizon > 200:
        raise InvalidParams("the MPC horizon must be a whole number of slots from 1 to 200, e.g. horizon = 10",
                            source=src, field="horizon", value=p.horizon)
    if p.lane_width <= 0:
        raise InvalidParams("the lane width must be positive (m), e.g. lane_width = 3.7", source=src,
                            field="lane_width", value=_value_text(p.lane_width))
    _in_range(p.lane_width, "lane_width", "lane_width", src)
    if p.vehicle_length is not None and p.vehicle_length < 0:
        raise InvalidParams("the vehicle length must be >= 0 (m), e.g. vehicle_length = 4.5", source=src,
                            field="vehicle_length", value=_value_text(p.vehicle_length))
    if p.vehicle_length is not None:
        _in_range(p.vehicle_length, "vehicle_length", "vehicle_length", src)
    for cls in ("iv", "hv"):
        vc = p.vehicle(cls)
        if vc.a_min >= 0:
            raise InvalidParams("the most rapid deceleration must be negative (m/s^2), e.g. a_min = -8.0",
                                source=src, field=f"{cls}.a_min", value=_value_text(vc.a_min))
        if vc.a_max <= 0:
            raise InvalidParams("the maximal acceleration must be positive (m/s^2), e.g. a_max = 4.0",
                                source=src, field=f"{cls}.a_max", value=_value_text(vc.a_max))
        if vc.v_max <= 0:
            raise InvalidParams("the maximal speed must be positive (m/s), e.g. v_max = 42.0", source=src,
                                field=f"{cls}.v_max", value=_value_text(vc.v_max))
        for key in CLASS_KEYS:
            _in_range(getattr(vc, key), key, f"{cls}.{key}", src)
    if not p.iv.a_min < p.hv.a_min:
        raise InvalidParams(
            f"IVs must brake harder than HVs (the paper assumes a^i_min < a^h_min), but iv.a_min = "
            f"{fstr(p.iv.a_min)} >= hv.a_min = {fstr(p.hv.a_min)}", source=src, field="iv.a_min",
            value=fstr(p.iv.a_min), hint="Make iv.a_min more negative than hv.a_min.")


def _get_horizon(value: Any, source: str | None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        if (isinstance(value, decimal.Decimal) and decimal_problem(value) is None
                and value == value.to_integral_value()):
            return int(value)
        raise InvalidParams("must be a whole number of slots, e.g. horizon = 10", source=source, field="horizon",
                            value=str(value))
    return value


def params_from_mapping(data: Mapping[str, Any], *, source: str | None = None, name: str | None = None) -> Params:
    """Build and validate a Params from a parsed TOML table (scalars only)."""
    if not isinstance(data, Mapping):
        raise InvalidParams("must be a table of keys", source=source, field="(top level)", value=None, hint=HINT)
    _check_keys(data, TOP_KEYS, prefix="", source=source)
    for key in REQUIRED_TOP:
        if key not in data:
            raise InvalidParams("is required but missing", source=source, field=key, value=None, hint=HINT)
    classes = {}
    for cls in ("iv", "hv"):
        table = data[cls]
        if not isinstance(table, Mapping):
            raise InvalidParams("must be a table with a_min, a_max, v_max", source=source, field=cls,
                                value=None, hint=HINT)
        _check_keys(table, CLASS_KEYS, prefix=f"{cls}.", source=source)
        for key in CLASS_KEYS:
            if key not in table:
                raise InvalidParams("is required but missing", source=source, field=f"{cls}.{key}", value=None,
                                    hint=HINT)
            if isinstance(table[key], list):
                raise InvalidParams("is a list: lists belong in a grid file (provesafe certify --grid)",
                                    source=source, field=f"{cls}.{key}", value=None, hint=HINT)
        classes[cls] = VehicleClass(*(parse_rational(table[k], field=f"{cls}.{k}", source=source)
                                      for k in CLASS_KEYS))
    for key in ("h", "d_min", "horizon", "lane_width", "vehicle_length"):
        if isinstance(data.get(key), list):
            raise InvalidParams("is a list: lists belong in a grid file (provesafe certify --grid)",
                                source=source, field=key, value=None, hint=HINT)
    pname = name if name is not None else data["name"] if "name" in data else (Path(source).stem if source
                                                                               else "params")
    if not safe_component(pname):
        raise InvalidParams("must be a short name of letters, digits, '_', '-' or '.', starting with a letter or "
                            "digit, without '..' (it becomes part of file names)", source=source,
                            field="name", value=pname, hint=HINT)
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise InvalidParams("must be text", source=source, field="description", value=desc, hint=HINT)
    vl = data.get("vehicle_length")
    p = Params(
        name=pname,
        h=parse_rational(data["h"], field="h", source=source),
        d_min=parse_rational(data["d_min"], field="d_min", source=source),
        horizon=_get_horizon(data["horizon"], source),
        lane_width=parse_rational(data["lane_width"], field="lane_width", source=source),
        iv=classes["iv"], hv=classes["hv"],
        vehicle_length=None if vl is None else parse_rational(vl, field="vehicle_length", source=source),
        description=desc, source=source,
    )
    validate(p)
    return p


def _read_toml(path: str | Path) -> dict[str, Any]:
    src = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InvalidParams("the file does not exist", source=src,
                            hint="Give the path of a params TOML file, or a shipped name such as 'paper' "
                                 "(see provesafe list).") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidParams(f"the file cannot be read ({exc.__class__.__name__})", source=src,
                            hint="Give a readable UTF-8 TOML file.") from None
    if len(text) > MAX_TOML_BYTES:
        raise InvalidParams(f"the file is larger than {MAX_TOML_BYTES // 1000} kB", source=src, hint=HINT)
    try:
        return tomllib.loads(text, parse_float=decimal.Decimal)
    except tomllib.TOMLDecodeError as exc:
        raise InvalidParams(f"is not valid TOML: {exc}", source=src, hint=HINT) from None
    except (ValueError, RecursionError) as exc:  # e.g. an integer literal of more than 4300 digits
        key = long_integer_key(text)
        if key is not None:
            raise InvalidParams(f"has more than {MAX_DIGITS} digits", source=src, field=key,
                                value="<an integer literal of thousands of digits>", hint=HINT) from None
        what = "nested too deeply" if isinstance(exc, RecursionError) else str(exc)[:120]
        raise InvalidParams(f"is not acceptable TOML: {what}", source=src, hint=HINT) from None


DATA_DIR = Path(__file__).parent / "data"


def shipped_params() -> dict[str, Path]:
    """The params files shipped with provesafe, by name."""
    return {p.stem: p for p in sorted((DATA_DIR / "params").glob("*.toml"))}


def resolve_params_path(name_or_path: str | Path) -> Path:
    """A shipped name (``paper``) or a file path."""
    text = str(name_or_path)
    shipped = shipped_params()
    if text in shipped:
        return shipped[text]
    path = Path(text)
    if path.exists() or text.endswith(".toml") or "/" in text:
        return path
    raise InvalidParams("is neither a file nor a shipped params name", source=text,
                        hint=did_you_mean(text, list(shipped)))


def load_params(name_or_path: str | Path = "paper") -> Params:
    """Load one parameter set (a shipped name such as ``'paper'``, or a TOML path)."""
    path = resolve_params_path(name_or_path)
    data = _read_toml(path)
    for key, value in _flat_items(data):
        if isinstance(value, list):
            raise InvalidParams("is a list: lists belong in a grid file (use --grid)", source=str(path),
                                field=key, value=None, hint=HINT)
    return params_from_mapping(data, source=str(path))


def _flat_items(data: Mapping[str, Any], prefix: str = "") -> Iterable[tuple[str, Any]]:
    for k, v in data.items():
        if isinstance(v, Mapping):
            yield from _flat_items(v, prefix=f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


def load_grid(name_or_path: str | Path, max_sets: int = 10_000) -> list[Params]:
    """Load a parameter grid: the params keys with lists as values, expanded as a Cartesian product.

    Scalars are held fixed. Each set is named ``<grid name>-<index>``; at most *max_sets* sets (a too large grid
    is refused naming its lists; a set that fails validation is refused naming the set, its values and the key).
    """
    path = resolve_params_path(name_or_path)
    src = str(path)
    data = _read_toml(path)
    base = data.get("name", path.stem)
    if not isinstance(base, str):
        raise InvalidParams("must be text", source=src, field="name", value=base, hint=HINT)
    axes: list[tuple[str, list[Any]]] = []
    for key, value in _flat_items(data):
        if isinstance(value, list):
            if not value:
                raise InvalidParams("is an empty list: give at least one value", source=src, field=key,
                                    value=None, hint=HINT)
            axes.append((key, value))
    total = 1
    for _, vals in axes:
        total *= len(vals)
    if total > max_sets:
        sizes = " x ".join(f"{key} ({len(vals)} values)" for key, vals in axes)
        raise InvalidParams(f"the grid has {total} parameter sets ({sizes}); at most {max_sets} are allowed",
                            source=src, field=max(axes, key=lambda a: len(a[1]))[0], value=None,
                            hint="Use fewer values per key.")
    out = []
    for i, combo in enumerate(itertools.product(*(vals for _, vals in axes))):
        d = _deep_copy(data)
        for (key, _), value in zip(axes, combo, strict=True):
            _set_path(d, key, value)
        d["name"] = f"{base}-{i}" if axes else base
        try:
            out.append(params_from_mapping(d, source=src))
        except InvalidParams as exc:  # name the set: which combination of the lists is not acceptable
            where = ", ".join(f"{key} = {_short(value)}" for (key, _), value in zip(axes, combo, strict=True))
            exc.message = f"in parameter set {d['name']!r} ({where}): {exc.message}"
            exc.args = (exc.paragraph(),)
            raise
    return out


def _deep_copy(d: Mapping[str, Any]) -> dict[str, Any]:
    return {k: (_deep_copy(v) if isinstance(v, Mapping) else v) for k, v in d.items()}


def _set_path(d: dict[str, Any], dotted: str, value: Any) -> None:
    parts = dotted.split(".")
    for p in parts[:-1]:
        d = d[p]
    d[parts[-1]] = value

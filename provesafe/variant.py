"""Protocol variants from TOML: a variant extends a protocol and overrides parts of it.

Every expression goes through the whitelist parser (``provesafe.expr``) and every distance is
checked to be a length. See docs/formats.md#variant for the keys.
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import sympy as sp

from .dims import dimension, require_dimension
from .distances import checked_distance
from .errors import InvalidVariant, ProvesafeError, did_you_mean
from .expr import parse_expression
from .protocol import Condition, K, Prediction, Protocol, Rule
from .protocols import BUILTIN, shipped_variants
from .vocabulary import DIMENSIONLESS, LENGTH, SPEED, SYM, SYMBOLS

TOP = ("name", "extends", "description", "distances", "rules", "prediction", "conditions", "gates", "multilane")
IV_HV_BEHIND = ("d1", "literal")
"""``[multilane] iv_hv_behind``: the multi-lane row of an IV followed by an HV (``Protocol.iv_hv_behind``)."""
HV_TARGET_SETS = ("lane", "lane-or-merging")
"""``[multilane] hv_target_set``: which vehicles the HV rule counts in its target lane (``Protocol.hv_target_set``)."""
HINT = "See docs/formats.md#variant."
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_.\-]{0,63}$")
YIELD_TO = ("all", "nearest")
"""``[gates] iv_yield``: the values of ``Protocol.yield_to``."""
_PRED_SYMBOLS = {"vL": SYM["vL"], "a": SYM["a"], "h": SYM["h"], "k": K, "a_i": SYM["a_i"], "a_h": SYM["a_h"]}


def _fail(msg: str, src: str, field: str, value: Any = None, hint: str = HINT) -> InvalidVariant:
    return InvalidVariant(msg, source=src, field=field, value=value, hint=hint)


def _expr(text: Any, *, field: str, src: str, allowed: Mapping[str, sp.Symbol] | None = None) -> sp.Expr:
    if not isinstance(text, str):
        raise _fail("must be an expression in quotes, e.g. \"v*h + d_min\"", src, field, text)
    try:
        return parse_expression(text, field=field, source=src, allowed=allowed)
    except ProvesafeError as exc:
        raise InvalidVariant(exc.message, source=src, field=field, value=text, hint=exc.hint) from None


def _table(data: Any, *, field: str, src: str) -> Mapping[str, Any]:
    if not isinstance(data, Mapping):
        raise _fail("must be a table", src, field, data)
    return data


def _keys(table: Mapping[str, Any], valid: tuple[str, ...], *, prefix: str, src: str) -> None:
    for key in table:
        if key not in valid:
            raise _fail("is not a known key", src, f"{prefix}{key}", hint=did_you_mean(key, list(valid)))


def variant_from_mapping(data: Mapping[str, Any], *, src: str, seen: tuple[str, ...] = ()) -> Protocol:
    """Build a Protocol from a parsed variant table."""

    _keys(data, TOP, prefix="", src=src)
    for key in ("name", "extends"):
        if key not in data:
            raise _fail("is required but missing", src, key)
    name = data["name"]
    if not isinstance(name, str) or not _NAME.match(name) or ".." in name:
        raise _fail("must be a short name starting with a letter (letters, digits, '_', '-', '.'; no '..': it becomes "
                    "part of file names)", src, "name", name)
    if name in BUILTIN:
        raise _fail(f"{name!r} is the id of a built-in protocol; choose another name", src, "name", name)
    shipped = shipped_variants()
    if name in shipped and not _same_file(src, shipped[name]):
        raise _fail(f"{name!r} is the name of a shipped variant ({shipped[name].name}); a user variant cannot "
                    "redefine it (its results and counterexamples would be taken for the shipped one's)", src,
                    "name", name, hint="Choose another name, e.g. my-" + name + ".")
    base_name = data["extends"]
    valid_bases = list(BUILTIN) + list(shipped)
    if not isinstance(base_name, str) or base_name not in valid_bases:
        raise _fail("is not a known protocol", src, "extends", base_name,
                    hint=did_you_mean(str(base_name), valid_bases))
    if base_name in seen or base_name == name:
        raise _fail("the variant extends itself (a cycle)", src, "extends", base_name)
    base = BUILTIN[base_name]() if base_name in BUILTIN else load_variant(shipped_variants()[base_name],
                                                                              seen=(*seen, name))
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise _fail("must be text", src, "description", desc)

    distances = dict(base.distances)
    for dname, spec in _table(data.get("distances", {}), field="distances", src=src).items():
        field = f"distances.{dname}"
        if not re.match(r"^[A-Za-z][A-Za-z0-9_]{0,15}$", dname) or dname in SYMBOLS:
            raise _fail("is not a valid distance name (a letter, then letters, digits, '_'; not a vocabulary "
                        "symbol)", src, field, dname)
        if isinstance(spec, str):
            if dname not in distances:
                raise _fail(f"{dname} is a new distance: give it as a table with args and expr", src, field, spec,
                            hint=f"e.g. [distances.{dname}] args = [\"v\", \"a\"], expr = \"...\". " + HINT)
            args = distances[dname].args
            expr = _expr(spec, field=field, src=src)
        else:
            t = _table(spec, field=field, src=src)
            _keys(t, ("args", "expr"), prefix=f"{field}.", src=src)
            args_list = t.get("args")
            if (not isinstance(args_list, list) or not args_list
                    or any(x not in ("v", "vL", "vF", "a") for x in args_list)
                    or len(set(args_list)) != len(args_list)):
                raise _fail("must be a list of distinct slots among v, vL, vF, a", src, f"{field}.args", args_list)
            expr = _expr(t.get("expr"), field=f"{field}.expr", src=src)
            args = tuple(args_list)
        distances[dname] = checked_distance(dname, args, expr, f"variant {name}", origin=src)

    rules = dict(base.rules)
    for key, spec in _table(data.get("rules", {}), field="rules", src=src).items():
        field = f"rules.{key}"
        if key not in rules:
            raise _fail("is not a row of the rule table", src, field, hint=did_you_mean(key, list(rules)))
        t = _table(spec, field=field, src=src)
        _keys(t, ("distance", "a"), prefix=f"{field}.", src=src)
        dist = t.get("distance", rules[key].distance)
        if not isinstance(dist, str) or dist not in distances:
            raise _fail("is not a distance of the variant", src, f"{field}.distance", dist,
                        hint=did_you_mean(str(dist), list(distances)))
        a = t.get("a", rules[key].a)
        if not isinstance(a, str) or a not in ("a_i", "a_h"):
            raise _fail("must be 'a_i' or 'a_h'", src, f"{field}.a", a)
        rules[key] = Rule(dist, a, f"variant {name}")

    prediction = base.prediction
    if "prediction" in data:
        t = _table(data["prediction"], field="prediction", src=src)
        _keys(t, ("speed", "advance", "clip", "accel"), prefix="prediction.", src=src)
        speed, advance = prediction.speed, prediction.advance
        if ("speed" in t) != ("advance" in t) and speed is None:
            raise _fail("give both speed and advance", src, "prediction", hint="e.g. speed = \"vL + (k+1)*a*h\", "
                        "advance = \"vL + (k+1)*a*h\". " + HINT)
        for key in ("speed", "advance"):
            if key in t:
                e = _expr(t[key], field=f"prediction.{key}", src=src, allowed=_PRED_SYMBOLS)
                dims = {n: SYMBOLS[n][0] for n in ("vL", "a", "h", "a_i", "a_h")}
                dims["k"] = DIMENSIONLESS
                try:
                    got = dimension(e, field=f"prediction.{key}", source=src, dims=dims)
                except ProvesafeError as exc:
                    raise InvalidVariant(exc.message, source=src, field=f"prediction.{key}", value=t[key]) from None
                if got != SPEED:
                    raise _fail(f"must be a speed (m/s) but is {got}", src, f"prediction.{key}", t[key])
                if key == "speed":
                    speed = e
                else:
                    advance = e
        clip = t.get("clip", prediction.clip)
        if clip is not None and not isinstance(clip, bool):
            raise _fail("must be true or false", src, "prediction.clip", clip)
        accel = t.get("accel", prediction.accel)
        if accel is not None and (not isinstance(accel, str) or accel not in ("rule", "hardest")):
            raise _fail("must be 'rule' or 'hardest'", src, "prediction.accel", accel)
        prediction = Prediction(speed, advance, clip, accel, f"variant {name}")

    conditions = dict(base.conditions)
    for cid, spec in _table(data.get("conditions", {}), field="conditions", src=src).items():
        field = f"conditions.{cid}"
        if cid not in conditions:
            raise _fail("is not a lane-change condition", src, field, hint=did_you_mean(cid, list(conditions)))
        t = _table(spec, field=field, src=src)
        _keys(t, ("distance", "args", "extra", "strict"), prefix=f"{field}.", src=src)
        old = conditions[cid]
        dist = t.get("distance", old.distance)
        if not isinstance(dist, str) or dist not in distances:
            raise _fail("is not a distance of the variant", src, f"{field}.distance", dist,
                        hint=did_you_mean(str(dist), list(distances)))
        cargs: dict[str, sp.Expr] = dict(old.args) if dist == old.distance else {}
        for slot, text in _table(t.get("args", {}), field=f"{field}.args", src=src).items():
            if slot not in distances[dist].args:
                raise _fail(f"is not a slot of {dist} ({', '.join(distances[dist].args)})", src, f"{field}.args.{slot}")
            cargs[slot] = _expr(text, field=f"{field}.args.{slot}", src=src)
        extra = _expr(t["extra"], field=f"{field}.extra", src=src) if "extra" in t else old.extra
        strict = t.get("strict", old.strict)
        if not isinstance(strict, bool):
            raise _fail("must be true or false", src, f"{field}.strict", strict)
        cond = Condition(cid, old.who, old.gap, dist, cargs, extra, strict, f"variant {name}")
        conditions[cid] = cond
    gates = _table(data.get("gates", {}), field="gates", src=src)
    _keys(gates, ("hv_light", "iv_yield", "iv_yield_gap"), prefix="gates.", src=src)
    light_gate = _light_gate(gates, base.light_gate, conditions, src=src)
    yield_to = gates.get("iv_yield", base.yield_to)
    if not isinstance(yield_to, str) or yield_to not in YIELD_TO:
        raise _fail(f"must be one of {', '.join(repr(x) for x in YIELD_TO)}", src, "gates.iv_yield", yield_to)
    yield_gap = gates.get("iv_yield_gap", base.yield_gap)
    if not isinstance(yield_gap, bool):
        raise _fail("must be true or false", src, "gates.iv_yield_gap", yield_gap)
    multilane = _table(data.get("multilane", {}), field="multilane", src=src)
    _keys(multilane, ("iv_hv_behind", "hv_target_set"), prefix="multilane.", src=src)
    iv_hv_behind = multilane.get("iv_hv_behind", base.iv_hv_behind)
    if iv_hv_behind is not None and (not isinstance(iv_hv_behind, str) or iv_hv_behind not in IV_HV_BEHIND):
        raise _fail(f"must be one of {', '.join(repr(x) for x in IV_HV_BEHIND)} (or left out: the reading "
                    "multi.iv-hv-behind decides)", src, "multilane.iv_hv_behind", iv_hv_behind)
    hv_target_set = multilane.get("hv_target_set", base.hv_target_set)
    if not isinstance(hv_target_set, str) or hv_target_set not in HV_TARGET_SETS:
        raise _fail(f"must be one of {', '.join(repr(x) for x in HV_TARGET_SETS)}", src, "multilane.hv_target_set",
                    hv_target_set)
    proto = Protocol(id=name, title=f"variant {name} of {base_name}", description=desc, distances=distances,
                     rules=rules, prediction=prediction, conditions=conditions, extends=base_name, origin=src,
                     light_gate=light_gate, yield_to=yield_to, yield_gap=yield_gap, iv_hv_behind=iv_hv_behind,
                     hv_target_set=hv_target_set)
    for cid in conditions:  # every condition's right-hand side must be a length
        try:
            require_dimension(proto.condition_rhs(cid), LENGTH, field=f"conditions.{cid}", source=src)
        except ProvesafeError as exc:
            raise InvalidVariant(exc.message, source=src, field=f"conditions.{cid}") from None
    return proto


def _light_gate(data: Any, base: tuple[str, ...], conditions: Mapping[str, Condition], *,
                src: str) -> tuple[str, ...]:
    """``[gates] hv_light = ["hv.ii", ...]``: the HV conditions that must hold before an HV's light may go on
    (``Protocol.light_gate``); inherited from the base when not given, ``[]`` removes the gate."""
    t = data
    if "hv_light" not in t:
        return base
    ids = t["hv_light"]
    if not isinstance(ids, list) or any(not isinstance(c, str) for c in ids) or len(set(ids)) != len(ids):
        raise _fail("must be a list of distinct condition ids, e.g. [\"hv.ii\"]", src, "gates.hv_light", ids)
    hv_ids = sorted(c for c, cond in conditions.items() if cond.who == "hv")
    for cid in ids:
        if cid not in hv_ids:
            raise _fail("is not a condition of the HV rule (an HV's light is gated by HV conditions only)", src,
                        "gates.hv_light", cid, hint=did_you_mean(cid, hv_ids))
    return tuple(sorted(ids))


def _same_file(a: str | Path, b: str | Path) -> bool:
    try:
        return Path(a).resolve() == Path(b).resolve()
    except (OSError, RuntimeError):
        return False


def load_variant(path: str | Path, *, seen: tuple[str, ...] = ()) -> Protocol:
    """Load and validate a variant TOML file."""
    src = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InvalidVariant("the file does not exist", source=src,
                             hint="Give the path of a variant TOML file or a shipped variant name "
                                  "(provesafe list).") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidVariant(f"the file cannot be read ({exc.__class__.__name__})", source=src) from None
    if len(text) > 200_000:
        raise InvalidVariant("the file is larger than 200 kB", source=src, hint=HINT)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InvalidVariant(f"is not valid TOML: {exc}", source=src, hint=HINT) from None
    except (ValueError, RecursionError) as exc:  # e.g. an integer literal of more than 4300 digits
        from .safeio import long_integer_key

        key = long_integer_key(text)
        what = "nested too deeply" if isinstance(exc, RecursionError) else str(exc)[:120]
        raise InvalidVariant(f"is not acceptable TOML: {what}", source=src, field=key, hint=HINT) from None
    return variant_from_mapping(data, src=src, seen=seen)

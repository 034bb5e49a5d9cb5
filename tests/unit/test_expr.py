"""The whitelist expression parser: what it reads, what it refuses, and that it runs nothing."""

from __future__ import annotations

import builtins
import importlib
from pathlib import Path
from typing import Any

import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from provesafe.errors import UnsafeExpression
from provesafe.expr import MAX_EXPONENT, format_expression, parse_expression
from provesafe.vocabulary import SYM

# the module (sympy.core.sympify the attribute is the function of the same name)
sympify_module = importlib.import_module("sympy.core.sympify")
sympy_parser = importlib.import_module("sympy.parsing.sympy_parser")

v, vL, vF, a, h, d_min = (SYM[n] for n in ("v", "vL", "vF", "a", "h", "d_min"))
a_i, a_h = SYM["a_i"], SYM["a_h"]


def parse(text: Any, **kwargs: Any) -> sp.Expr:
    return parse_expression(text, field="D0", source="variant.toml", **kwargs)


# -- what it reads ------------------------------------------------------------------------

KNOWN = [
    ("v**2/(-2*a) + v*h - a*h**2/2", v**2 / (-2 * a) + v * h - a * h**2 / 2),
    ("(v**2 - vL**2)/(-2*a) + (v - vL)*h - a*h**2/2 + d_min",
     (v**2 - vL**2) / (-2 * a) + (v - vL) * h - a * h**2 / 2 + d_min),
    ("0.5*v", sp.Rational(1, 2) * v),
    ("0.1", sp.Rational(1, 10)),
    ("1e-3*h", sp.Rational(1, 1000) * h),
    ("2.5E2", sp.Integer(250)),
    ("1_000.25", sp.Rational(4001, 4)),
    ("-v**2", -(v**2)),
    ("v - h*a - d_min", v - h * a - d_min),
    ("v/h/a", v / h / a),
    ("+v", v),
    ("2**-1*v", v / 2),
    ("v**(1/2)", sp.sqrt(v)),
    ("v**-1", 1 / v),
    ("v**0.5", sp.sqrt(v)),
    ("v**10", v**10),
    ("sqrt(-2*a*d_min)", sp.sqrt(-2 * a * d_min)),
    ("Max(d_min, v*h)", sp.Max(d_min, v * h)),
    ("Min(v, vL, vF)", sp.Min(v, vL, vF)),
    ("Abs(v - vL)", sp.Abs(v - vL)),
    ("3/2*(a_h - a_i)*h**2*vL/(-a_i*h)", sp.Rational(3, 2) * (a_h - a_i) * h**2 * vL / (-a_i * h)),
    ("  (v)\t", v),
]


@pytest.mark.parametrize(("text", "expected"), KNOWN, ids=[t for t, _ in KNOWN])
def test_known_parses(text: str, expected: sp.Expr) -> None:
    """A well-formed text parses to the expression built by hand."""
    assert expected == parse(text)


def test_decimal_is_exact() -> None:
    """A decimal literal becomes an exact rational, never a float."""
    result = parse("0.1*v")
    coefficient, rest = result.as_coeff_Mul()
    assert sp.Rational(1, 10) == coefficient
    assert isinstance(coefficient, sp.Rational)
    assert v == rest
    assert not result.atoms(sp.Float)


def test_custom_allowed_names() -> None:
    """Only the names in *allowed* are accepted when it is given."""
    k = sp.Symbol("k", integer=True)
    assert k * h == parse("k*h", allowed={"k": k, "h": h})
    with pytest.raises(UnsafeExpression) as info:
        parse("v*h", allowed={"k": k, "h": h})
    assert "expressions may use k, h and" in info.value.message


def test_long_flat_sum_is_not_deep() -> None:
    """A long sum counts as flat, not as deeply nested."""
    assert 900 * v == parse("+".join(["v"] * 900))


def test_depth_limit_boundary() -> None:
    """Nesting 60 levels deep is accepted and 61 levels is refused."""
    assert -v == parse("-" * 59 + "v")
    assert v == parse("(" * 60 + "v" + ")" * 60)
    with pytest.raises(UnsafeExpression, match="nested deeper than 60"):
        parse("-" * 60 + "v")
    with pytest.raises(UnsafeExpression, match="nested deeper than 60"):
        parse("(" * 61 + "v" + ")" * 61)


def test_exponent_limit_boundary() -> None:
    """An exponent of magnitude 10 is accepted; 11 is refused, also when built up."""
    assert v**-MAX_EXPONENT == parse("v**-10")
    for text in ("v**11", "v**-11", "(v**10)**2", "v**10*v**10"):
        with pytest.raises(UnsafeExpression, match="exponent"):
            parse(text)


def test_error_carries_field_source_value_and_allowed_list() -> None:
    """A refusal names the field, the source and the text, and lists what is allowed."""
    with pytest.raises(UnsafeExpression) as info:
        parse("v + x")
    err = info.value
    assert ("D0", "variant.toml", "v + x") == (err.field, err.source, err.value)
    assert "name 'x' is not allowed" in err.message
    assert ("expressions may use v, vL, vF, a, a_i, a_h, a_max, v_max, h, d_min, gap, W, T and "
            "+ - * / ** sqrt Max Min Abs") in err.message


def test_unknown_name_suggests_closest() -> None:
    """An unknown name gets a 'did you mean' hint with the closest vocabulary name."""
    with pytest.raises(UnsafeExpression) as info:
        parse("vl*h")
    assert info.value.hint is not None
    assert info.value.hint.startswith("Did you mean 'vL'?")


def test_unknown_function_suggests_closest() -> None:
    """An unknown function gets a hint with the closest allowed function."""
    with pytest.raises(UnsafeExpression) as info:
        parse("max(v, h)")
    assert info.value.hint is not None
    assert "Did you mean 'Max'?" in info.value.hint


# -- what it refuses ----------------------------------------------------------------------

HOSTILE = [
    ("__import__('os').system('x')", "calling a method (.system"),
    ("__import__('os')", "name '__import__' is not allowed"),
    ("().__class__", "attribute access (.__class__)"),
    ("lambda: 0", "a lambda is not allowed"),
    ("open('f')", "calling open(...) is not allowed"),
    ("v.real", "attribute access (.real)"),
    ("x[0]", "a subscript"),
    ("'abc'", "a string is not allowed"),
    ("b'abc'", "a bytes literal is not allowed"),
    ("v if h else a", "a conditional expression"),
    ("v < h", "a comparison (<)"),
    ("v and h", "a boolean operator"),
    ("not v", "the operator not"),
    ("v % h", "the operator %"),
    ("v // h", "the operator //"),
    ("Max(v)", "Max takes at least 2 arguments but is given 1"),
    ("Min()", "Min takes at least 2 arguments but is given 0"),
    ("sqrt(v, h)", "sqrt takes exactly 1 argument but is given 2"),
    ("Abs()", "Abs takes exactly 1 argument but is given 0"),
    ("Max(*[v,h])", "a starred argument"),
    ("Max(v, h=1)", "a keyword argument"),
    ("f(v)", "calling f(...) is not allowed"),
    ("v(h)", "calling v(...) is not allowed"),
    ("sympify('v')", "calling sympify(...) is not allowed"),
    ("__builtins__", "name '__builtins__' is not allowed"),
    ("sqrt", "sqrt without a call"),
    ("1j", "a complex number"),
    ("v**v", "exponent is not a rational number"),
    ("v**sqrt(4)", "exponent is not a rational number"),
    ("v**100", "the exponent 100 is larger than 10"),
    ("(" * 200 + "v" + ")" * 200, "nested deeper than 60"),
    ("v+" * 5000 + "v", "longer than the limit of 2000"),
    ("", "the expression is empty"),
    ("   ", "the expression is empty"),
    ("None", "the constant None"),
    ("True", "the constant True"),
    ("...", "the constant Ellipsis"),
    ("print(1)", "calling print(...) is not allowed"),
    ("[v]", "a list"),
    ("{v}", "a set"),
    ("{v: h}", "a dictionary"),
    ("(v, h)", "a tuple"),
    ("[x for x in ()]", "a comprehension"),
    ("v := 1", "an assignment expression (:=)"),
    ("(v := 1)", "an assignment expression (:=)"),
    ('f"{v}"', "an f-string"),
    ("v;h", "not valid syntax"),
    ("v +", "not valid syntax"),
    ("\x00", "not valid syntax"),
    ("1/0", "divides by zero"),
    ("v/(h - h)", "divides by zero"),
    ("sqrt(-v)", "is not real"),
    ("(((9**10)**10)**10)**10", "too large"),
    ("sqrt(" + "7" * 1500 + ")", "under a root"),
    ("1e999999999", "too large"),
]


@pytest.mark.parametrize(("text", "problem"), HOSTILE, ids=[repr(t)[:40] for t, _ in HOSTILE])
def test_hostile_text_is_refused(text: str, problem: str) -> None:
    """A text outside the grammar is refused with a message naming the problem."""
    with pytest.raises(UnsafeExpression) as info:
        parse(text)
    assert problem in info.value.message
    assert "expressions may use v, vL" in info.value.message
    assert "+ - * / ** sqrt Max Min Abs" in info.value.message
    assert text == info.value.value


@pytest.mark.parametrize("value", [None, 3, 0.5, b"v", ["v"]])
def test_non_text_is_refused(value: object) -> None:
    """A value that is not a string is refused."""
    with pytest.raises(UnsafeExpression, match="must be text"):
        parse(value)


def test_nothing_is_executed(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Parsing hostile text never opens, evaluates, imports or sympifies anything."""
    sentinel = tmp_path / "provesafe_pwned"
    calls: list[str] = []
    real_import = builtins.__import__
    real_sympify = sympify_module.sympify

    def forbidden(name: str) -> Any:
        def call(*args: Any, **kwargs: Any) -> Any:
            calls.append(name)
            raise AssertionError(f"{name} called during parsing")
        return call

    def watched_import(name: str, *args: Any, **kwargs: Any) -> Any:
        if name.split(".")[0] in ("os", "subprocess", "pathlib", "shutil", "sys", "socket"):
            calls.append(f"import {name}")
        return real_import(name, *args, **kwargs)

    def watched_sympify(a: Any, *args: Any, **kwargs: Any) -> Any:
        if isinstance(a, str):
            calls.append(f"sympify({a!r})")
        return real_sympify(a, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", watched_import)
    for name in ("open", "eval", "exec"):
        monkeypatch.setattr(builtins, name, forbidden(name))
    monkeypatch.setattr(sympify_module, "sympify", watched_sympify)
    monkeypatch.setattr(sympy_parser, "parse_expr", forbidden("parse_expr"))

    attacks = [text for text, _ in HOSTILE] + [
        f"open({str(sentinel)!r}, 'w')",
        f"__import__('os').system('touch {sentinel}')",
        f"__import__('pathlib').Path({str(sentinel)!r}).touch()",
        f"exec(\"open({str(sentinel)!r}, 'w')\")",
        f"eval(\"open({str(sentinel)!r}, 'w')\")",
        f"Max(v, open({str(sentinel)!r}, 'w'))",
        f"v**(open({str(sentinel)!r}, 'w'))",
        "sympify('v')",
    ]
    for text in attacks:
        with pytest.raises(UnsafeExpression):
            parse(text)
    for text, expected in KNOWN:
        assert expected == parse(text)
    assert [] == calls
    assert not sentinel.exists()


# -- format_expression --------------------------------------------------------------------

@pytest.mark.parametrize(("expr", "names"), [
    (sp.Max(v, vL * h), ["Max("]),
    (sp.Min(v, d_min / h), ["Min("]),
    (sp.Abs(v - vL), ["Abs("]),
    (sp.sqrt(v - vL), ["sqrt("]),
    (sp.sqrt(-2 * a * d_min) + sp.Max(d_min, v * h) / 3, ["sqrt(", "Max("]),
])
def test_format_uses_grammar_names(expr: sp.Expr, names: list[str]) -> None:
    """Max, Min, Abs and sqrt print with their grammar names and read back."""
    text = format_expression(expr)
    assert all(name in text for name in names)
    assert expr == parse(text)


@pytest.mark.parametrize("expr", [sp.Float(0.5) * v, sp.cos(v / vL), sp.pi * v, sp.I * v])
def test_format_refuses_outside_grammar(expr: sp.Expr) -> None:
    """An expression the grammar cannot write is refused, not printed wrongly."""
    with pytest.raises(ValueError, match="cannot be written"):
        format_expression(expr)


def test_format_refuses_non_expression() -> None:
    """A value that is not a sympy expression is refused."""
    with pytest.raises(TypeError):
        format_expression("v")  # type: ignore[arg-type]


# -- round trip on random trees -----------------------------------------------------------

class _Rejected(Exception):
    """The tree builds a value the parser must refuse."""


Tree = tuple[Any, ...]
NAMES = sorted(SYM)


def _leaves() -> st.SearchStrategy[Tree]:
    return st.one_of(
        st.sampled_from(NAMES).map(lambda n: ("name", n)),
        st.integers(0, 20).map(lambda i: ("int", i)),
        st.tuples(st.integers(0, 9999), st.integers(1, 3)).map(lambda mk: ("dec", *mk)),
    )


def _extend(children: st.SearchStrategy[Tree]) -> st.SearchStrategy[Tree]:
    return st.one_of(
        st.tuples(st.sampled_from(["+", "-", "*", "/"]), children, children),
        st.tuples(st.just("neg"), children),
        st.tuples(st.just("pow"), children, st.integers(-3, 3), st.booleans()),
        st.tuples(st.sampled_from(["sqrt", "Abs"]), children),
        st.tuples(st.sampled_from(["Max", "Min"]), st.lists(children, min_size=2, max_size=3)),
    )


TREES = st.recursive(_leaves(), _extend, max_leaves=8)


def render(tree: Tree) -> str:
    kind = tree[0]
    if kind == "name":
        return str(tree[1])
    if kind == "int":
        return str(tree[1])
    if kind == "dec":
        mantissa, places = tree[1], tree[2]
        digits = str(mantissa).rjust(places + 1, "0")
        return f"{digits[:-places]}.{digits[-places:]}"
    if kind in ("+", "-", "*", "/"):
        return f"({render(tree[1])} {kind} {render(tree[2])})"
    if kind == "neg":
        return f"(-{render(tree[1])})"
    if kind == "pow":
        exponent = f"({tree[2]})" if tree[3] else str(tree[2])
        return f"({render(tree[1])})**{exponent}"
    if kind in ("sqrt", "Abs"):
        return f"{kind}({render(tree[1])})"
    return f"{kind}({', '.join(render(child) for child in tree[1])})"


def _checked(value: sp.Expr) -> sp.Expr:
    """The parser's rules on every intermediate value: finite, real, exponents <= 10."""
    if value.has(sp.zoo, sp.nan, sp.oo, -sp.oo, sp.I):
        raise _Rejected
    if any(isinstance(p.exp, sp.Rational) and abs(p.exp) > MAX_EXPONENT for p in value.atoms(sp.Pow)):
        raise _Rejected
    return value


def build(tree: Tree) -> sp.Expr:
    """The sympy value of a tree, built with Python operators on sympy objects."""
    kind = tree[0]
    if kind == "name":
        return SYM[tree[1]]
    if kind == "int":
        return sp.Integer(tree[1])
    if kind == "dec":
        return sp.Rational(tree[1], 10 ** tree[2])
    try:
        if kind in ("+", "-", "*", "/"):
            left, right = build(tree[1]), build(tree[2])
            ops = {"+": lambda: left + right, "-": lambda: left - right,
                   "*": lambda: left * right, "/": lambda: left / right}
            return _checked(ops[kind]())
        if kind == "neg":
            return _checked(-build(tree[1]))
        if kind == "pow":
            return _checked(build(tree[1]) ** tree[2])
        if kind == "sqrt":
            return _checked(sp.sqrt(build(tree[1])))
        if kind == "Abs":
            return _checked(sp.Abs(build(tree[1])))
        args = [build(child) for child in tree[1]]
        return _checked(sp.Max(*args) if kind == "Max" else sp.Min(*args))
    except (TypeError, ValueError, ArithmeticError):
        raise _Rejected from None


@settings(max_examples=200, deadline=None)
@given(TREES)
def test_random_trees_parse_and_round_trip(tree: Tree) -> None:
    """A random well-formed text parses to the tree's sympy value, and formatting reads back."""
    text = render(tree)
    try:
        expected = build(tree)
    except _Rejected:
        with pytest.raises(UnsafeExpression):
            parse(text)
        return
    actual = parse(text)
    assert expected == actual
    assert 0 == sp.expand((parse(format_expression(actual)) - actual).doit())

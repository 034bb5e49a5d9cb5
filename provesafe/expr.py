"""A whitelist parser for the arithmetic expressions users write in variant files.

The text is parsed with Python's :mod:`ast` module (which only *parses*; nothing is compiled
or run) and the syntax tree is walked node by node.  Every node kind that is not explicitly
allowed is rejected with :class:`~provesafe.errors.UnsafeExpression`.  The sympy expression is
built directly from the allowed nodes with sympy constructors; the text is never handed to
``eval``, ``exec``, ``compile``, ``sympify`` or ``parse_expr``.

The grammar accepted::

    expr   := number | name | expr op expr | -expr | +expr | (expr) | call
    op     := + | - | * | / | **          (the exponent of ** must be a rational constant)
    call   := sqrt(expr) | Abs(expr) | Max(expr, expr, ...) | Min(expr, expr, ...)
    number := integer or decimal literal  (0.5 is read exactly as 1/2, never as a float)

Limits: at most 2000 characters, nesting depth at most 60, exponents at most 10 in magnitude.
An expression that divides by zero or takes the square root of a quantity that is always
negative (giving a non-real result) is rejected too.
"""

from __future__ import annotations

import ast
import re
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import sympy as sp

from provesafe.errors import UnsafeExpression, did_you_mean
from provesafe.vocabulary import SYM

__all__ = ["MAX_DEPTH", "MAX_EXPONENT", "MAX_LENGTH", "format_expression", "parse_expression"]

#: longest expression text accepted [characters]
MAX_LENGTH = 2000
#: deepest nesting accepted (parentheses, calls, unary signs, right operands)
MAX_DEPTH = 60
#: largest |exponent| accepted in a power, in the text and in the built expression
MAX_EXPONENT = 10

#: the callable names and how many positional arguments each takes (min, max; None = no max)
_FUNCTION_ARITY: dict[str, tuple[int, int | None]] = {
    "sqrt": (1, 1),
    "Max": (2, None),
    "Min": (2, None),
    "Abs": (1, 1),
}
_FUNCTION_NAMES = tuple(_FUNCTION_ARITY)
_OPERATORS_TEXT = "+ - * / ** " + " ".join(_FUNCTION_NAMES)

# Size guards against numbers that are cheap to write but expensive to compute, e.g.
# ((9**10)**10)**10 or sqrt of a 2000-digit integer (sympy factors radicands).
_MAX_NUMBER_BITS = 4096
_MAX_RADICAND_BITS = 1024
_MAX_DECIMAL_EXPONENT = 400

_DECIMAL = re.compile(r"^(?P<int>\d*)(?:\.(?P<frac>\d*))?(?:[eE](?P<exp>[+-]?\d+))?$")

_BINARY_SYMBOL: dict[type[ast.operator], str] = {
    ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**",
    ast.FloorDiv: "//", ast.Mod: "%", ast.MatMult: "@", ast.LShift: "<<", ast.RShift: ">>",
    ast.BitOr: "|", ast.BitAnd: "&", ast.BitXor: "^",
}
_UNARY_SYMBOL: dict[type[ast.unaryop], str] = {
    ast.UAdd: "+", ast.USub: "-", ast.Not: "not", ast.Invert: "~",
}
_COMPARE_SYMBOL: dict[type[ast.cmpop], str] = {
    ast.Eq: "==", ast.NotEq: "!=", ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=",
    ast.Is: "is", ast.IsNot: "is not", ast.In: "in", ast.NotIn: "not in",
}
#: node kinds that are never allowed, with the words used to name them in messages
_FORBIDDEN_KIND: dict[type[ast.AST], str] = {
    ast.Attribute: "attribute access (.name)",
    ast.Subscript: "a subscript ([...])",
    ast.Lambda: "a lambda",
    ast.IfExp: "a conditional expression (... if ... else ...)",
    ast.BoolOp: "a boolean operator (and, or)",
    ast.NamedExpr: "an assignment expression (:=)",
    ast.JoinedStr: "an f-string",
    ast.FormattedValue: "an f-string",
    ast.Starred: "a starred argument (*)",
    ast.List: "a list ([...])",
    ast.Tuple: "a tuple (a, b)",
    ast.Set: "a set ({...})",
    ast.Dict: "a dictionary ({...: ...})",
    ast.ListComp: "a comprehension",
    ast.SetComp: "a comprehension",
    ast.DictComp: "a comprehension",
    ast.GeneratorExp: "a generator expression",
    ast.Await: "await",
    ast.Yield: "yield",
    ast.YieldFrom: "yield",
    ast.Slice: "a slice (a:b)",
}


@dataclass(frozen=True)
class _Limits:
    max_length: int | None = MAX_LENGTH
    max_depth: int | None = MAX_DEPTH
    max_exponent: int | None = MAX_EXPONENT


_STRICT = _Limits()
# used by format_expression to check that its output reads back: syntax only, no size limits
_SYNTAX_ONLY = _Limits(max_length=None, max_depth=None, max_exponent=None)


def parse_expression(text: str, *, field: str, source: str | None = None,
                     allowed: Mapping[str, sp.Symbol] | None = None) -> sp.Expr:
    """Parse *text* into a sympy expression over the names in *allowed*.

    *allowed* maps each name the text may use to its sympy symbol; it defaults to the
    vocabulary (:data:`provesafe.vocabulary.SYM`).  *field* and *source* say where the text
    came from (e.g. the key and the variant file) and are carried by the error.

    Raises :class:`~provesafe.errors.UnsafeExpression` for anything outside the grammar of
    this module (see the module docstring); the message names what is not allowed and lists
    what is.
    """
    names = SYM if allowed is None else allowed
    return _Parser(text, field=field, source=source, allowed=names, limits=_STRICT).parse()


def format_expression(expr: sp.Expr) -> str:
    """Print *expr* in the grammar :func:`parse_expression` reads.

    The output reads back to an expression mathematically equal to *expr* (the difference expands
    to 0; sympy may canonicalise the re-read expression differently, e.g. ``-(T + W)/T`` reads back
    as ``(-T - W)/T``); this is checked,
    and a :class:`ValueError` is raised for an expression the grammar cannot write (floats,
    other functions, ``I``, ``pi``, ...); a :class:`TypeError` for a non-sympy argument.
    The size limits of the parser are not applied to the check, so e.g. ``v**20`` formats
    (but would not parse from a variant file).
    """
    if not isinstance(expr, sp.Expr):
        raise TypeError(f"not a sympy expression: {expr!r}")
    if expr.has(sp.Float):
        raise ValueError(f"{sp.sstr(expr)} cannot be written in the expression grammar: it holds a float; "
                         "use exact rationals")
    text = sp.sstr(expr)
    symbols = {s.name: s for s in expr.free_symbols if isinstance(s, sp.Symbol)}
    try:
        back = _Parser(text, field="expression", source=None, allowed=symbols,
                       limits=_SYNTAX_ONLY).parse()
    except UnsafeExpression as err:
        raise ValueError(f"{text} cannot be written in the expression grammar: {err.message}") from err
    if back != expr and sp.expand((back - expr).doit()) != 0:
        raise ValueError(f"{text} cannot be written in the expression grammar: it reads back as {back}")
    return text


class _Parser:
    """Walks the syntax tree of one expression text and builds the sympy expression."""

    def __init__(self, text: object, *, field: str, source: str | None,
                 allowed: Mapping[str, sp.Symbol], limits: _Limits) -> None:
        self.raw = text
        self.field = field
        self.source = source
        self.allowed = allowed
        self.limits = limits
        self.text = ""

    # -- errors ---------------------------------------------------------------------------

    def _allowed_text(self) -> str:
        names = ", ".join(self.allowed) if self.allowed else "no names"
        return f"expressions may use {names} and {_OPERATORS_TEXT}"

    def _error(self, message: str, hint: str | None = None) -> UnsafeExpression:
        return UnsafeExpression(
            message.rstrip(".") + "; " + self._allowed_text() + ".",
            source=self.source, field=self.field, value=self.raw,
            hint=hint or "Write the expression with these names, numbers, parentheses and operators.")

    def _not_allowed(self, what: str, hint: str | None = None, *, why: str = "") -> UnsafeExpression:
        return self._error(f"{what} is not allowed" + (f" ({why})" if why else ""), hint)

    # -- entry ----------------------------------------------------------------------------

    def parse(self) -> sp.Expr:
        if not isinstance(self.raw, str):
            raise self._error(f"the expression must be text, not {type(self.raw).__name__}")
        text = self.raw.strip()
        if not text:
            raise self._error("the expression is empty", "Give an expression such as v*h.")
        limit = self.limits.max_length
        if limit is not None and len(text) > limit:
            raise self._error(f"the expression is {len(text)} characters long, longer than the "
                              f"limit of {limit}", "Split it or simplify it.")
        self._check_bracket_depth(text)
        self.text = text
        tree = self._syntax_tree(text)
        result = self._build(tree.body, 1)
        return result

    def _check_bracket_depth(self, text: str) -> None:
        limit = self.limits.max_depth
        if limit is None:
            return
        depth = 0
        for char in text:
            if char in "([{":
                depth += 1
                if depth > limit:
                    raise self._error(f"brackets are nested deeper than {limit} levels")
            elif char in ")]}":
                depth -= 1

    def _syntax_tree(self, text: str) -> ast.Expression:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # e.g. SyntaxWarning for odd literals
                return ast.parse(text, mode="eval")
        except SyntaxError as err:
            if ":=" in text:
                raise self._not_allowed(_FORBIDDEN_KIND[ast.NamedExpr]) from None
            detail = err.msg or "invalid syntax"
            where = f" at column {err.offset}" if err.offset else ""
            raise self._error(f"the expression is not valid syntax ({detail}{where})") from None
        except (RecursionError, MemoryError):
            raise self._error("the expression is nested too deeply to read") from None
        except ValueError as err:  # e.g. null bytes on some Python versions
            raise self._error(f"the expression is not valid syntax ({err})") from None

    # -- tree walk ------------------------------------------------------------------------

    def _enter(self, depth: int) -> None:
        limit = self.limits.max_depth
        if limit is not None and depth > limit:
            raise self._error(f"the expression is nested deeper than {limit} levels")

    def _build(self, node: ast.AST, depth: int) -> sp.Expr:
        self._enter(depth)
        if isinstance(node, ast.BinOp):
            return self._build_binary_chain(node, depth)
        if isinstance(node, ast.UnaryOp):
            return self._build_unary(node, depth)
        if isinstance(node, ast.Constant):
            return self._build_constant(node)
        if isinstance(node, ast.Name):
            return self._build_name(node)
        if isinstance(node, ast.Call):
            return self._build_call(node, depth)
        raise self._not_allowed(self._describe_forbidden(node))

    def _describe_forbidden(self, node: ast.AST) -> str:
        if isinstance(node, ast.Compare):
            ops = " ".join(_COMPARE_SYMBOL.get(type(op), type(op).__name__) for op in node.ops)
            return f"a comparison ({ops})"
        for kind, words in _FORBIDDEN_KIND.items():
            if isinstance(node, kind):
                if isinstance(node, ast.Attribute):
                    return f"attribute access (.{node.attr})"
                return words
        return f"the syntax {type(node).__name__}"

    def _build_binary_chain(self, node: ast.BinOp, depth: int) -> sp.Expr:
        # Walk down the left spine iteratively, so that a long sum v + v + ... + v does not
        # count as deep nesting, then fold left to right exactly as Python's operators would.
        spine: list[ast.BinOp] = []
        current: ast.AST = node
        while isinstance(current, ast.BinOp):
            spine.append(current)
            current = current.left
        value = self._build(current, depth + 1)
        for binop in reversed(spine):
            value = self._apply_binary(binop, value, depth)
        return value

    def _apply_binary(self, node: ast.BinOp, left: sp.Expr, depth: int) -> sp.Expr:
        op = type(node.op)
        if op is ast.Pow:
            exponent = self._build_exponent(node.right, depth + 1)
            return self._power(left, exponent)
        if op not in (ast.Add, ast.Sub, ast.Mult, ast.Div):
            raise self._not_allowed(f"the operator {_BINARY_SYMBOL.get(op, op.__name__)}")
        right = self._build(node.right, depth + 1)
        if op is ast.Add:
            return self._construct(sp.Add, left, right)
        if op is ast.Sub:
            return self._construct(sp.Add, left, self._multiply(sp.S.NegativeOne, right))
        if op is ast.Mult:
            return self._multiply(left, right)
        return self._multiply(left, self._power(right, sp.S.NegativeOne))

    def _build_unary(self, node: ast.UnaryOp, depth: int) -> sp.Expr:
        op = type(node.op)
        if op not in (ast.USub, ast.UAdd):
            raise self._not_allowed(f"the operator {_UNARY_SYMBOL.get(op, op.__name__)}")
        operand = self._build(node.operand, depth + 1)
        if op is ast.UAdd:
            return operand
        return self._multiply(sp.S.NegativeOne, operand)

    def _build_constant(self, node: ast.Constant) -> sp.Expr:
        value = node.value
        if isinstance(value, bool) or value is None or value is Ellipsis:
            raise self._not_allowed(f"the constant {value!r}")
        if isinstance(value, int):
            return sp.Integer(value)
        if isinstance(value, float):
            return self._decimal(node)
        if isinstance(value, complex):
            raise self._not_allowed(f"a complex number ({value!r})")
        if isinstance(value, str):
            raise self._not_allowed("a string")
        if isinstance(value, bytes):
            raise self._not_allowed("a bytes literal")
        raise self._not_allowed(f"the constant {value!r}")

    def _decimal(self, node: ast.Constant) -> sp.Rational:
        """The exact rational value of a decimal literal, read from its text (no float)."""
        segment = ast.get_source_segment(self.text, node)
        literal = (segment if segment is not None else repr(node.value)).replace("_", "")
        match = _DECIMAL.match(literal)
        if match is None or not (match["int"] or match["frac"]):
            raise self._not_allowed(f"the number {literal}")
        digits = (match["int"] or "") + (match["frac"] or "")
        exponent = int(match["exp"] or 0) - len(match["frac"] or "")
        if abs(exponent) > _MAX_DECIMAL_EXPONENT + len(digits):
            raise self._error(f"the number {literal} is too large or too small")
        mantissa = int(digits)
        if exponent >= 0:
            return sp.Rational(mantissa * 10**exponent)
        return sp.Rational(mantissa, 10**-exponent)

    def _build_name(self, node: ast.Name) -> sp.Expr:
        name = node.id
        if name.startswith("__"):
            raise self._not_allowed(f"name {name!r}", why="names starting with __ are never allowed")
        if name in self.allowed:
            return self.allowed[name]
        if name in _FUNCTION_ARITY:
            raise self._not_allowed(f"{name} without a call", f"Write {name}(...).")
        if name in ("True", "False", "None"):
            raise self._not_allowed(f"the constant {name}")
        hint = _suggest(name, list(self.allowed)) if self.allowed else None
        raise self._not_allowed(f"name {name!r}", hint, why="it is not a known symbol")

    def _build_call(self, node: ast.Call, depth: int) -> sp.Expr:
        func = node.func
        if not isinstance(func, ast.Name):
            if isinstance(func, ast.Attribute):
                raise self._not_allowed(f"calling a method (.{func.attr}(...))")
            raise self._not_allowed("calling anything but " + ", ".join(_FUNCTION_NAMES))
        name = func.id
        if name.startswith("__"):
            raise self._not_allowed(f"name {name!r}", why="names starting with __ are never allowed")
        if name not in _FUNCTION_ARITY:
            hint = _suggest(name, list(_FUNCTION_NAMES))
            raise self._not_allowed(f"calling {name}(...)", hint,
                                    why=f"only {', '.join(_FUNCTION_NAMES)} may be called")
        if node.keywords:
            raise self._not_allowed(f"a keyword argument in a call ({name}(...=...))")
        if any(isinstance(arg, ast.Starred) for arg in node.args):
            raise self._not_allowed(f"a starred argument in a call ({name}(*...))")
        low, high = _FUNCTION_ARITY[name]
        count = len(node.args)
        if count < low or (high is not None and count > high):
            wanted = f"exactly {low}" if high == low else f"at least {low}"
            plural = "" if low == 1 else "s"
            raise self._error(f"{name} takes {wanted} argument{plural} but is given {count}")
        args = [self._build(arg, depth + 1) for arg in node.args]
        if name == "sqrt":
            return self._power(args[0], sp.S.Half)
        if name == "Abs":
            return self._construct(sp.Abs, args[0])
        if name == "Max":
            return self._construct(sp.Max, *args)
        return self._construct(sp.Min, *args)

    def _build_exponent(self, node: ast.AST, depth: int) -> sp.Rational:
        """An exponent: a rational constant built from literals with + - * / ** only."""
        shown = ast.get_source_segment(self.text, node) or "?"
        hint = "Exponents must be rational constants such as 2, -1 or (1/2)."
        if any(isinstance(sub, (ast.Name, ast.Call)) for sub in ast.walk(node)):
            raise self._not_allowed(f"a power whose exponent is not a rational number (**{shown})", hint)
        value = self._build(node, depth)
        if not isinstance(value, sp.Rational):
            raise self._not_allowed(f"a power whose exponent is not a rational number (**{shown})", hint)
        limit = self.limits.max_exponent
        if limit is not None and abs(value) > limit:
            raise self._error(f"the exponent {value} is larger than {limit} in magnitude; such "
                              "a power is not allowed")
        return value

    # -- guarded sympy construction -------------------------------------------------------

    def _construct(self, build: Callable[..., sp.Expr], *args: sp.Expr) -> sp.Expr:
        try:
            result = build(*args)
        except (TypeError, ValueError, ArithmeticError, RecursionError) as err:
            raise self._error(f"the expression cannot be built ({type(err).__name__}: {err})") from None
        return result

    def _multiply(self, left: sp.Expr, right: sp.Expr) -> sp.Expr:
        if _number_bits(left) + _number_bits(right) > _MAX_NUMBER_BITS:
            raise self._error("the numbers in the expression are too large")
        return self._check_powers(self._construct(sp.Mul, left, right))

    def _power(self, base: sp.Expr, exponent: sp.Rational) -> sp.Expr:
        cost = _number_bits(base) * max(1, abs(int(exponent.p)))
        if exponent.q != 1 and cost > _MAX_RADICAND_BITS:
            raise self._error("the numbers under a root in the expression are too large")
        if cost > _MAX_NUMBER_BITS:
            raise self._error("the numbers in the expression are too large")
        result = self._construct(sp.Pow, base, exponent)
        if result.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
            raise self._error(f"the expression divides by zero ({sp.sstr(base)} ** {exponent}); "
                              "division by zero is not allowed")
        if result.has(sp.I):
            raise self._error(f"the root of {sp.sstr(base)}, which is always negative, is not real; "
                              "a non-real value is not allowed")
        return self._check_powers(result)

    def _check_powers(self, result: sp.Expr) -> sp.Expr:
        """Reject a built power with a too large exponent, e.g. (v**10)**10 or v**10*v**10."""
        limit = self.limits.max_exponent
        if limit is not None:
            for power in result.atoms(sp.Pow):
                exponent = power.exp
                if isinstance(exponent, sp.Rational) and abs(exponent) > limit:
                    raise self._error(f"the power {sp.sstr(power)} has an exponent larger than "
                                      f"{limit} in magnitude, which is not allowed")
        return result


def _suggest(name: str, options: list[str]) -> str:
    """A 'did you mean' hint; a name differing only in case (vl for vL, max for Max) wins."""
    same_case = [option for option in options if option.lower() == name.lower()]
    return did_you_mean(same_case[0] if len(same_case) == 1 else name, options)


def _number_bits(expr: sp.Expr) -> int:
    """Total binary size of the rational numbers in *expr* (a cost estimate)."""
    if isinstance(expr, sp.Symbol):
        return 0
    total = 0
    for number in expr.atoms(sp.Rational):
        total += int(number.p).bit_length() + int(number.q).bit_length()
    return total

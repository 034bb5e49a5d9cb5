"""Rigorous enclosures of real numbers (balls), for the part of an exact replay that is not rational.

The unicycle step of eq. (1) has trigonometric values, so the pose of a vehicle that changes lanes is
not rational. The exact replay (``provesafe.sim.multilane``) keeps every other quantity a
``fractions.Fraction`` and carries such a pose, and everything computed from it, as a ``Ball``: an
``arb`` of python-flint (midpoint and radius, every operation rounded outward, so the ball always
contains the real value), at ``PREC_BITS`` bits while ``precision()`` is active.

A comparison whose answer differs between points of the balls raises ``Undecided``: the replay then
stops there and says so, instead of guessing a branch. ``rmin`` / ``rmax`` never need to decide
(they return a ball enclosing the minimum), so a Max/Min in a formula does not stop a replay.

A value is *real-exact* when it is a ``Fraction``, an ``int`` or a ``Ball``; ``real(x)`` turns a float or an
exact sympy rational into a ``Fraction`` (a float at its exact binary value) and passes a Ball through.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterable, Iterator
from fractions import Fraction
from typing import Any

from flint import arb, ctx, fmpq

PREC_BITS = 256
"""Working precision of the balls [bits]; widths after a lane change of some hundred slots stay < 1e-60."""


class Undecided(ArithmeticError):
    """Two enclosures overlap, so the order of the real values they enclose is not known."""


@contextlib.contextmanager
def precision(bits: int = PREC_BITS) -> Iterator[None]:
    """Run the block with ball arithmetic at *bits* bits (python-flint's context is process-wide)."""
    old = ctx.prec
    ctx.prec = max(old, bits)
    try:
        yield
    finally:
        ctx.prec = old


def _arb(x: Any) -> arb:
    if isinstance(x, Ball):
        return x.a
    if isinstance(x, arb):
        return x
    if isinstance(x, Fraction):
        return arb(fmpq(x.numerator, x.denominator))
    if isinstance(x, int | float):
        return arb(x)
    raise TypeError(f"cannot enclose {x!r} in a ball")


def _frac_text(x: Fraction) -> str:
    return str(x.numerator) if x.denominator == 1 else f"{x.numerator}/{x.denominator}"


def _exact_fraction(a: arb) -> Fraction:
    """An exact arb point (a midpoint or an end point) as a Fraction."""
    mant, expo = a.man_exp()
    m, e = int(mant), int(expo)
    return Fraction(m * 2 ** e) if e >= 0 else Fraction(m, 2 ** -e)


class Ball:
    """A real number known to lie in [lower, upper] (an outward-rounded arb ball)."""

    __slots__ = ("a",)
    __hash__ = None  # type: ignore[assignment]

    def __init__(self, value: Any) -> None:
        self.a = _arb(value)

    # arithmetic (mixed with Fraction / int / float operands)
    def __add__(self, o: Any) -> Ball:
        return Ball(self.a + _arb(o))

    __radd__ = __add__

    def __sub__(self, o: Any) -> Ball:
        return Ball(self.a - _arb(o))

    def __rsub__(self, o: Any) -> Ball:
        return Ball(_arb(o) - self.a)

    def __mul__(self, o: Any) -> Ball:
        return Ball(self.a * _arb(o))

    __rmul__ = __mul__

    def __truediv__(self, o: Any) -> Ball:
        d = _arb(o)
        if d.contains(0):
            raise Undecided("division by an enclosure that contains 0")
        return Ball(self.a / d)

    def __rtruediv__(self, o: Any) -> Ball:
        if self.a.contains(0):
            raise Undecided("division by an enclosure that contains 0")
        return Ball(_arb(o) / self.a)

    def __pow__(self, n: int) -> Ball:
        if not isinstance(n, int):
            raise TypeError("only integer powers of a ball")
        return Ball(self.a ** n)

    def __neg__(self) -> Ball:
        return Ball(-self.a)

    def __pos__(self) -> Ball:
        return self

    def __abs__(self) -> Ball:
        return Ball(abs(self.a))

    # comparisons: decided, or Undecided
    def _decide(self, o: Any, yes: bool, no: bool, op: str) -> bool:
        if yes:
            return True
        if no:
            return False
        raise Undecided(f"cannot decide {self} {op} {o}: the enclosures overlap")

    def __lt__(self, o: Any) -> bool:
        b = _arb(o)
        return self._decide(o, bool(self.a < b), bool(self.a >= b), "<")

    def __le__(self, o: Any) -> bool:
        b = _arb(o)
        return self._decide(o, bool(self.a <= b), bool(self.a > b), "<=")

    def __gt__(self, o: Any) -> bool:
        b = _arb(o)
        return self._decide(o, bool(self.a > b), bool(self.a <= b), ">")

    def __ge__(self, o: Any) -> bool:
        b = _arb(o)
        return self._decide(o, bool(self.a >= b), bool(self.a < b), ">=")

    def __eq__(self, o: object) -> bool:
        try:
            b = _arb(o)
        except TypeError:
            return NotImplemented
        if self.a.is_exact() and b.is_exact():
            return bool(self.a == b)
        return self._decide(o, False, not self.a.overlaps(b), "==")

    def __ne__(self, o: object) -> bool:
        eq = self.__eq__(o)
        return eq if eq is NotImplemented else not eq

    # conversions and views
    def __float__(self) -> float:
        return float(self.a.mid())

    @property
    def lower(self) -> Fraction:
        """An exact rational lower bound (at ``PREC_BITS`` bits: outside ``precision()`` arb would round the end
        point to the context's 53 bits, a valid but much looser bound)."""
        with precision():
            return _exact_fraction(self.a.lower())

    @property
    def upper(self) -> Fraction:
        """An exact rational upper bound (see ``lower``)."""
        with precision():
            return _exact_fraction(self.a.upper())

    def bounds(self, digits: int = 30) -> tuple[Fraction, Fraction]:
        """(lower, upper) rounded outward to *digits* decimal places: shorter, still rigorous, bounds."""
        q = 10 ** digits
        return Fraction(math.floor(self.lower * q), q), Fraction(math.ceil(self.upper * q), q)

    @classmethod
    def from_bounds(cls, lower: Fraction, upper: Fraction) -> Ball:
        """A ball containing [lower, upper]."""
        if lower > upper:
            raise ValueError("lower > upper")
        return cls(_arb(lower).union(_arb(upper)))

    def text(self, digits: int = 30) -> str:
        """``"lower..upper"`` with the outward-rounded bounds as exact rationals (``Ball.parse`` reads it)."""
        lo, hi = self.bounds(digits)
        return f"{_frac_text(lo)}..{_frac_text(hi)}"

    @classmethod
    def parse(cls, text: str) -> Ball:
        lo, sep, hi = text.partition("..")
        if not sep:
            raise ValueError(f"not a ball's text: {text!r}")
        return cls.from_bounds(Fraction(lo), Fraction(hi))

    @property
    def width(self) -> float:
        return float(self.a.rad()) * 2

    def __repr__(self) -> str:
        return f"Ball({self.a.str(10, radius=True)})"

    __str__ = __repr__


def real(x: Any) -> Fraction | Ball:
    """A Ball as it is; a Fraction, int, float (its exact binary value) or sympy rational as a Fraction."""
    if isinstance(x, Ball | Fraction):
        return x
    if isinstance(x, int | float):
        return Fraction(x)
    p, q = getattr(x, "p", None), getattr(x, "q", None)
    if isinstance(p, int) and isinstance(q, int):
        return Fraction(p, q)
    raise TypeError(f"{x!r} is not a rational or a ball")


def _elementary(x: Any, name: str, at_zero: int) -> Fraction | Ball:
    """The arb function *name* of x as a ball; the exact value *at_zero* when x is an exact 0."""
    if not isinstance(x, Ball) and x == 0:
        return Fraction(at_zero)
    return Ball(getattr(_arb(x), name)())


def sin(x: Any) -> Fraction | Ball:
    """sin x, exact at x = 0."""
    return _elementary(x, "sin", 0)


def cos(x: Any) -> Fraction | Ball:
    """cos x, exact at x = 0."""
    return _elementary(x, "cos", 1)


def sinc(x: Any) -> Fraction | Ball:
    """sin(x)/x (1 at x = 0), exact at x = 0."""
    return _elementary(x, "sinc", 1)


def sqrt(x: Any) -> Ball:
    a = _arb(x)
    if a < 0:
        raise ValueError("sqrt of a negative number")
    return Ball(a.nonnegative_part().sqrt())


def _pick(values: Iterable[Any], big: bool) -> Any:
    vals = list(values)
    if not any(isinstance(v, Ball) for v in vals):
        return max(vals) if big else min(vals)
    out = _arb(vals[0])
    for v in vals[1:]:
        out = out.max(_arb(v)) if big else out.min(_arb(v))
    return Ball(out)


def rmin(*values: Any) -> Any:
    """min of rationals and balls without deciding an order (a ball enclosing the minimum if any is a ball)."""
    return _pick(values[0] if len(values) == 1 and not isinstance(values[0], Ball | Fraction | int | float)
                 else values, False)


def rmax(*values: Any) -> Any:
    """max, as ``rmin``."""
    return _pick(values[0] if len(values) == 1 and not isinstance(values[0], Ball | Fraction | int | float)
                 else values, True)


def certainly(test: Any) -> bool:
    """Evaluate a thunk that compares enclosures: True only if decided true (Undecided counts as False)."""
    try:
        return bool(test())
    except Undecided:
        return False


__all__ = ["PREC_BITS", "Ball", "Undecided", "certainly", "cos", "precision", "real", "rmax", "rmin",
           "sin", "sinc", "sqrt"]

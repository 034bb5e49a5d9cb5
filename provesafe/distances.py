"""The paper's safe following distances as sympy expressions over the vocabulary.

Each distance is a ``Distance``: a name, its argument slots and an expression in which the
slots appear as vocabulary symbols (``v``, ``vL``, ``a``). ``Distance.call`` substitutes actual
arguments for the slots, all at once.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import sympy as sp

from .dims import require_dimension
from .errors import DimensionError, InvalidVariant
from .vocabulary import LENGTH, SYM

v, vL, a, a_i, a_h, h, d_min = (SYM[n] for n in ("v", "vL", "a", "a_i", "a_h", "h", "d_min"))


@dataclass(frozen=True)
class Distance:
    """A safe distance [m]: ``expr`` over the slots ``args`` (plus parameter symbols)."""

    name: str
    args: tuple[str, ...]
    expr: sp.Expr
    source: str

    def call(self, *values: sp.Expr | int, **named: sp.Expr | int) -> sp.Expr:
        """The distance with its slots replaced (simultaneously) by the given expressions."""
        if len(values) > len(self.args):
            raise TypeError(f"{self.name} takes {len(self.args)} arguments ({', '.join(self.args)})")
        mapping: dict[str, sp.Expr] = dict(zip(self.args, (sp.sympify(x) for x in values), strict=False))
        for key, value in named.items():
            if key not in self.args:
                raise TypeError(f"{self.name} has no argument {key!r}")
            mapping[key] = sp.sympify(value)
        missing = [n for n in self.args if n not in mapping]
        if missing:
            raise TypeError(f"{self.name} needs argument(s) {', '.join(missing)}")
        return self.expr.xreplace({SYM[k]: val for k, val in mapping.items()})

    def check_units(self) -> None:
        """Raise DimensionError unless the distance is a length."""
        require_dimension(self.expr, LENGTH, field=f"distances.{self.name}")


def D0_expr() -> sp.Expr:
    """Following distance of an IV in a platoon, eq. (6) [m].

    D0_s(v, vL, a) = (v^2 - vL^2)/(-2a) + (v - vL) h - a h^2/2 + d_min, with v, vL the own and
    leader speed over the previous slot [m/s] and a the most rapid deceleration (negative) [m/s^2].
    """
    return (v**2 - vL**2) / (-2 * a) + (v - vL) * h - a * h**2 / 2 + d_min


def ds_expr() -> sp.Expr:
    """Safe distance of the paper's reference [3], as quoted in Section II.A [m].

    d_s(v, a) = v^2/(-2a) + v h - a h^2/2 (no d_min term in the quotation; see the interpretation
    ``ds.dmin``).
    """
    return v**2 / (-2 * a) + v * h - a * h**2 / 2


def D1_expr() -> sp.Expr:
    """Following distance of an IV followed by an HV, eq. (8) of Theorem 2 [m].

    D1_s(v, vL) = v^2/(-2 a_h) - vL^2/(-2 a_i) + (v - vL) h
                  - 3/2 (a_h - a_i) h^2 vL/(-a_i h) - a_h h^2/2 + d_min.
    """
    return (v**2 / (-2 * a_h) - vL**2 / (-2 * a_i) + (v - vL) * h
            - sp.Rational(3, 2) * (a_h - a_i) * h**2 * vL / (-a_i * h) - a_h * h**2 / 2 + d_min)


def paper_distances() -> dict[str, Distance]:
    """The three distances of the paper, by name."""
    return {
        "D0": Distance("D0", ("v", "vL", "a"), D0_expr(), "eq. (6)"),
        "ds": Distance("ds", ("v", "a"), ds_expr(), "ref. [3], quoted in Section II.A"),
        "D1": Distance("D1", ("v", "vL"), D1_expr(), "eq. (8), Theorem 2"),
    }


def checked_distance(name: str, args: tuple[str, ...], expr: sp.Expr, source: str,
                     *, origin: str | None = None) -> Distance:
    """A Distance whose expression is checked to be a length and to use only its slots and parameters."""
    allowed = set(args) | {"a_i", "a_h", "a_max", "v_max", "h", "d_min", "W"}
    for s in expr.free_symbols:
        if s.name not in allowed:  # type: ignore[attr-defined]
            raise InvalidVariant(
                f"the expression uses {s.name!r}, which is not an argument of {name} ({', '.join(args)}) "  # type: ignore[attr-defined]
                "nor a parameter", source=origin, field=f"distances.{name}", value=str(expr),
                hint="Use only the distance's arguments and a_i, a_h, a_max, v_max, h, d_min, W.")
    d = Distance(name, args, expr, source)
    try:
        d.check_units()
    except DimensionError as exc:
        raise InvalidVariant(f"{name} must be a length (m): {exc.message}", source=origin,
                             field=f"distances.{name}", value=str(expr)) from None
    return d


def substitute(expr: sp.Expr, values: Mapping[sp.Symbol, sp.Expr]) -> sp.Expr:
    """Simultaneous substitution (``xreplace``), never evaluating text."""
    return expr.xreplace(dict(values))

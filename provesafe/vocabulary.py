"""The vocabulary of provesafe: every symbol an expression may use, with its SI dimension.

Names follow DESIGN.md: ``v``, ``vL``, ``vF`` are own / leader / follower speed during the
previous slot [m/s]; ``a`` is "the braking in use" [m/s^2] (the slot a distance is called with);
``a_i``, ``a_h`` the most rapid deceleration of an IV / an HV [m/s^2] (negative); ``a_max``
[m/s^2], ``v_max`` [m/s], ``h`` [s], ``d_min`` [m], ``gap`` [m], ``W`` lane width [m],
``T`` a time [s].

A dimension is a pair (length exponent, time exponent): m/s is (1, -1).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import sympy as sp


@dataclass(frozen=True)
class Dim:
    """A physical dimension L^length T^time."""

    length: Fraction
    time: Fraction

    def __mul__(self, other: Dim) -> Dim:
        return Dim(self.length + other.length, self.time + other.time)

    def __pow__(self, k: Fraction | int) -> Dim:
        k = Fraction(k)
        return Dim(self.length * k, self.time * k)

    def __str__(self) -> str:
        if self == DIMENSIONLESS:
            return "dimensionless"
        parts = []
        for base, e in (("m", self.length), ("s", self.time)):
            if e == 1:
                parts.append(base)
            elif e != 0:
                parts.append(f"{base}^{e}")
        return " ".join(parts)


DIMENSIONLESS = Dim(Fraction(0), Fraction(0))
LENGTH = Dim(Fraction(1), Fraction(0))
TIME = Dim(Fraction(0), Fraction(1))
SPEED = Dim(Fraction(1), Fraction(-1))
ACCEL = Dim(Fraction(1), Fraction(-2))

#: name -> (dimension, one-line meaning with unit)
SYMBOLS: dict[str, tuple[Dim, str]] = {
    "v": (SPEED, "own speed during the previous slot [m/s]"),
    "vL": (SPEED, "leader speed during the previous slot [m/s]"),
    "vF": (SPEED, "follower speed during the previous slot [m/s]"),
    "a": (ACCEL, "the most rapid deceleration in use, negative [m/s^2]"),
    "a_i": (ACCEL, "most rapid deceleration of an IV, negative [m/s^2]"),
    "a_h": (ACCEL, "most rapid deceleration of an HV, negative [m/s^2]"),
    "a_max": (ACCEL, "maximal acceleration [m/s^2]"),
    "v_max": (SPEED, "maximal speed [m/s]"),
    "h": (TIME, "sampling period [s]"),
    "d_min": (LENGTH, "minimal gap [m]"),
    "gap": (LENGTH, "x_lead - x at the start of the slot [m]"),
    "W": (LENGTH, "lane width [m]"),
    "T": (TIME, "a time, e.g. of a lane change [s]"),
}

#: symbols that are parameters (substituted from Params) rather than state
PARAMETER_NAMES = ("a_i", "a_h", "a_max", "v_max", "h", "d_min", "W")

_SIGN = {"a": {"negative": True}, "a_i": {"negative": True}, "a_h": {"negative": True},
         "a_max": {"positive": True}, "v_max": {"positive": True}, "h": {"positive": True},
         "d_min": {"nonnegative": True}, "W": {"positive": True}, "T": {"positive": True},
         "v": {"nonnegative": True}, "vL": {"nonnegative": True}, "vF": {"nonnegative": True}}

#: the sympy symbol of each vocabulary name (real, with the sign the paper gives it)
SYM: dict[str, sp.Symbol] = {
    name: sp.Symbol(name, real=True, **_SIGN.get(name, {})) for name in SYMBOLS
}

#: functions an expression may call
FUNCTIONS: dict[str, object] = {"sqrt": sp.sqrt, "Max": sp.Max, "Min": sp.Min, "Abs": sp.Abs}


def dimension_of_name(name: str) -> Dim:
    """The dimension of a vocabulary symbol."""
    return SYMBOLS[name][0]

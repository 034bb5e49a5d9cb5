"""The motion model of the paper (Liu, Ma, Kumar), Section II.A, eq. (1).

Inputs are held constant over a slot ``[t, t+h)``.  Along a lane a vehicle moves as
``x_{t+h} = x_t + v_t h``; in the plane it is a unicycle with speed v [m/s] and turn rate
omega [rad/s].  Units: positions in m, heading in rad, speeds in m/s, accelerations in m/s^2,
the sampling period h in s.

Every function works on several kinds of numbers and keeps exact inputs exact:

* ``float`` / ``int``: floating point results (``math``);
* ``numpy`` arrays (any argument an ``ndarray``): elementwise, broadcast, without warnings;
* ``fractions.Fraction`` and sympy numbers or expressions: exact results (sympy for the
  unicycle, whose trigonometric values are not rational; ``Fraction`` stays ``Fraction``
  where only + - * and max / min are needed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, overload

import numpy as np
import numpy.typing as npt
import sympy as sp

__all__ = ["SpeedRange", "UnicycleState", "speed_bounds", "speed_bounds_steps", "step_1d", "step_unicycle",
           "step_unicycle_enclosed"]

FloatArray = npt.NDArray[np.float64]


@overload
def step_1d(x: float, v: float, h: float) -> float: ...
@overload
def step_1d(x: Fraction, v: Fraction, h: Fraction) -> Fraction: ...
@overload
def step_1d(x: FloatArray, v: FloatArray | float, h: FloatArray | float) -> FloatArray: ...
@overload
def step_1d(x: sp.Expr, v: sp.Expr, h: sp.Expr) -> sp.Expr: ...
def step_1d(x: Any, v: Any, h: Any) -> Any:
    """Position after one slot along a lane, Section II.A: x_{t+h} = x_t + v_t h [m].

    x: position at t [m]; v: speed held over [t, t+h) [m/s]; h: sampling period [s].
    Works for floats, numpy arrays (elementwise), ``Fraction`` and sympy numbers; exact
    inputs give an exact result (nothing is converted to float).
    """
    return x + v * h


@dataclass(frozen=True)
class UnicycleState:
    """A planar pose: position x, y [m] and heading theta [rad] (from the x axis)."""

    x: Any
    y: Any
    theta: Any


def step_unicycle(state: UnicycleState, v: Any, omega: Any, h: Any) -> UnicycleState:
    """Pose after one slot of the unicycle model, eq. (1) of the paper.

    With speed v [m/s] and turn rate omega [rad/s] held over [t, t+h) (h in s)::

        omega != 0:  x' = 2 v/omega sin(omega h/2) cos(theta + omega h/2) + x
                     y' = 2 v/omega sin(omega h/2) sin(theta + omega h/2) + y
                     theta' = omega h + theta
        omega == 0:  x' = v h cos(theta) + x,  y' = v h sin(theta) + y,  theta' = theta

    Dispatch on the kinds of the inputs:

    * any input a numpy array: elementwise and broadcast; the chord factor 2 sin(omega h/2)/omega
      is computed as ``h * np.sinc(omega h / (2 pi))``, which equals h exactly at omega == 0,
      so no division by zero (and no warning) happens; the omega == 0 branch is selected with
      ``np.where``;
    * any input a ``Fraction`` or a sympy object: exact with ``sympy.sin`` / ``sympy.cos``;
      ``Fraction`` and ``int`` become ``sympy.Rational`` and a float becomes the rational of
      its exact binary value; the result holds sympy expressions.  A symbolic omega that may
      be zero gives the ``sympy.sinc`` form, valid for every omega;
    * otherwise (``int`` / ``float``): floating point with ``math``.
    """
    values = (state.x, state.y, state.theta, v, omega, h)
    if any(isinstance(value, np.ndarray) for value in values):
        return _unicycle_numpy(state, v, omega, h)
    if any(isinstance(value, (Fraction, sp.Basic)) for value in values):
        return _unicycle_exact(state, v, omega, h)
    return _unicycle_float(state, float(v), float(omega), float(h))


def step_unicycle_enclosed(state: UnicycleState, v: Any, omega: Any, h: Any) -> UnicycleState:
    """Eq. (1) with rigorous enclosures: the inputs are Fractions or ``ball.Ball`` values, and so is the pose.

    Written as x' = x + v h sinc(omega h/2) cos(theta + omega h/2) (the same chord as eq. (1); sinc(0) = 1),
    y' likewise with sin, theta' = theta + omega h [m, m, rad]. Each trigonometric value is an outward-rounded
    ball, so the result contains the exact pose; with omega = 0 and theta = 0 it stays an exact Fraction."""
    from . import ball

    half = omega * h / 2
    chord = v * h * ball.sinc(half)
    heading = state.theta + half
    return UnicycleState(state.x + chord * ball.cos(heading), state.y + chord * ball.sin(heading),
                         state.theta + omega * h)


def _unicycle_float(state: UnicycleState, v: float, omega: float, h: float) -> UnicycleState:
    x, y, theta = float(state.x), float(state.y), float(state.theta)
    if omega == 0:
        return UnicycleState(v * h * math.cos(theta) + x, v * h * math.sin(theta) + y, theta)
    half = omega * h / 2
    # 2 v/omega sin(omega h/2) = v h sin(half)/half; half can underflow to 0 for tiny omega
    chord = v * h * (math.sin(half) / half if half != 0 else 1.0)
    return UnicycleState(chord * math.cos(theta + half) + x, chord * math.sin(theta + half) + y,
                         omega * h + theta)


def _unicycle_numpy(state: UnicycleState, v: Any, omega: Any, h: Any) -> UnicycleState:
    x, y, theta, v_, w, h_ = np.broadcast_arrays(
        *(np.asarray(value, dtype=np.float64) for value in (state.x, state.y, state.theta, v, omega, h)))
    straight = w == 0
    half = w * h_ / 2
    chord = v_ * h_ * np.sinc(w * h_ / (2 * np.pi))  # = 2 v/omega sin(omega h/2); = v h at 0
    x_next = np.where(straight, v_ * h_ * np.cos(theta) + x, chord * np.cos(theta + half) + x)
    y_next = np.where(straight, v_ * h_ * np.sin(theta) + y, chord * np.sin(theta + half) + y)
    theta_next = np.where(straight, theta, w * h_ + theta)
    return UnicycleState(x_next, y_next, theta_next)


def _exact(value: Any) -> sp.Expr:
    if isinstance(value, sp.Basic):
        return value  # type: ignore[return-value]
    if isinstance(value, Fraction):
        return sp.Rational(value.numerator, value.denominator)
    if isinstance(value, bool):
        raise TypeError(f"not a number: {value!r}")
    if isinstance(value, int):
        return sp.Integer(value)
    if isinstance(value, float):
        return sp.Rational(value)  # the float's exact binary value
    raise TypeError(f"not a number: {value!r}")


def _unicycle_exact(state: UnicycleState, v: Any, omega: Any, h: Any) -> UnicycleState:
    x, y, theta, v_, w, h_ = (_exact(value) for value in (state.x, state.y, state.theta, v, omega, h))
    zero = w.is_zero
    if zero:
        return UnicycleState(v_ * h_ * sp.cos(theta) + x, v_ * h_ * sp.sin(theta) + y, theta)
    half = w * h_ / 2
    # undecided (symbolic omega): the sinc form, right for omega == 0 as well
    chord = 2 * v_ / w * sp.sin(half) if zero is False else v_ * h_ * sp.sinc(half)
    return UnicycleState(chord * sp.cos(theta + half) + x, chord * sp.sin(theta + half) + y,
                         w * h_ + theta)


@dataclass(frozen=True)
class SpeedRange:
    """The speeds reachable in the next slot, eqs. (3)-(4): lower <= v <= upper [m/s]."""

    lower: Any
    upper: Any


def speed_bounds(v_prev: Any, a_min: Any, a_max: Any, v_max: Any, h: Any) -> SpeedRange:
    """Speed range for the next slot, eqs. (3)-(4) of the paper [m/s].

    lower = max(0, v_prev + a_min h) and upper = min(v_max, v_prev + a_max h), with v_prev the
    speed in the previous slot [m/s], a_min < 0 the most rapid deceleration and a_max the
    maximal acceleration [m/s^2], v_max the maximal speed [m/s] and h the sampling period [s].
    Exact for ``Fraction`` (builtin max / min), ``sympy.Max`` / ``sympy.Min`` for sympy
    inputs, elementwise (``np.maximum`` / ``np.minimum``) when any input is a numpy array.
    The range is empty (lower > upper) only for inputs outside the paper's assumptions.
    """
    return speed_bounds_steps(v_prev, a_min * h, a_max * h, v_max)


def speed_bounds_steps(v_prev: Any, down: Any, up: Any, v_max: Any) -> SpeedRange:
    """Eqs. (3)-(4) with the speed changes of one slot given: down = a_min h, up = a_max h [m/s].

    The engines' float paths pass the products computed exactly and rounded once (``float(a_min * h)``),
    so every float bound is the same number wherever it is computed.
    """
    slowest = v_prev + down
    fastest = v_prev + up
    values = (v_prev, down, up, v_max)
    if any(isinstance(value, np.ndarray) for value in values):
        return SpeedRange(np.maximum(0.0, slowest), np.minimum(v_max, fastest))
    if any(isinstance(value, sp.Basic) for value in values):
        return SpeedRange(sp.Max(sp.S.Zero, slowest), sp.Min(v_max, fastest))
    zero = 0.0 if isinstance(slowest, float) else slowest * 0  # a zero of the inputs' own kind (Fraction(0))
    return SpeedRange(max(zero, slowest), min(v_max, fastest))

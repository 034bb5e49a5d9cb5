"""Footprints of vehicles in the plane (the ``safe=length`` reading in multi-lane worlds): rotated L x width
rectangles behind the reference point x, and their separating-axis distance (> 0 separated, <= 0 overlapping)."""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any

import numpy as np

from ..ball import cos as bcos
from ..ball import rmax
from ..ball import sin as bsin
from .steering import CAR_WIDTH, CAR_WIDTH_EXACT


def separation_exact(run: Any, i: int, j: int, L: Fraction) -> Any:
    """``separation`` in exact arithmetic: exact rationals while both headings are 0 (then it is the larger of
    the gaps along x and along y of the two axis-aligned rectangles), enclosures once a heading has turned [m].
    The axes are (cos, sin) pairs of the headings, unit vectors in exact arithmetic."""
    half_l, half_w = L / 2, CAR_WIDTH_EXACT / 2
    frames: list[Any] = []
    for k in (i, j):
        c, s = bcos(run.theta[k]), bsin(run.theta[k])
        frames.append(((run.x[k] - half_l * c, run.y[k] - half_l * s), ((c, s), (-s, c))))
    (ci, ai), (cj, aj) = frames
    seps = []
    for ax in (*ai, *aj):
        ri = abs(ai[0][0] * ax[0] + ai[0][1] * ax[1]) * half_l + abs(ai[1][0] * ax[0] + ai[1][1] * ax[1]) * half_w
        rj = abs(aj[0][0] * ax[0] + aj[0][1] * ax[1]) * half_l + abs(aj[1][0] * ax[0] + aj[1][1] * ax[1]) * half_w
        seps.append(abs((ci[0] - cj[0]) * ax[0] + (ci[1] - cj[1]) * ax[1]) - ri - rj)
    return rmax(seps)


def corners(x: float, y: float, th: float, L: float) -> tuple[np.ndarray, np.ndarray]:
    c, s = math.cos(th), math.sin(th)
    centre = np.array([x - L / 2 * c, y - L / 2 * s])
    return centre, np.array([[c, s], [-s, c]])


def separation(run: Any, i: int, j: int, L: float) -> float:
    """Separating-axis distance of two rotated L x CAR_WIDTH footprints [m]: > 0 separated, <= 0 overlapping."""
    ci, ai = corners(run.x[i], run.y[i], run.theta[i], L)
    cj, aj = corners(run.x[j], run.y[j], run.theta[j], L)
    half = np.array([L / 2, CAR_WIDTH / 2])
    best = -math.inf
    for axis in (*ai, *aj):
        ri = float(np.abs(ai @ axis) @ half)
        rj = float(np.abs(aj @ axis) @ half)
        best = max(best, abs(float((ci - cj) @ axis)) - ri - rj)
    return best

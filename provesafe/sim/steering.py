"""The steering profile of a lane change and the vehicle footprint (our choices: the paper leaves the angular
region Omega_t of MPC (15) to its ref. [3] and gives no vehicle width).

With Y the target lane's centre, theta_ref = theta_max tanh((Y - y) / 1.5 m) and omega = (theta_ref - theta) / 0.15 s,
clipped to |omega| <= 0.6 rad/s and so that theta_{t+h} stays in [theta_min, theta_max] = [-pi/8, pi/8]; the lane
change completes when |y - Y| < 0.05 m and |theta| < 0.01 rad.
"""

from __future__ import annotations

import math
from fractions import Fraction

THETA_MAX = math.pi / 8
"""theta_max = -theta_min [rad] of MPC (15)'s heading constraint (our choice; the paper gives none)."""
CAR_WIDTH = 1.8
"""Vehicle width [m] for footprints and lane occupancy."""
CAR_WIDTH_EXACT = Fraction(9, 5)
"""CAR_WIDTH as an exact rational (the exact replay)."""
Y_SCALE = 1.5
TAU = 0.15
OMEGA_MAX = 0.6
Y_TOL = 0.05
THETA_TOL = 0.01
STEERING = (f"theta_ref = (pi/8) tanh((Y - y)/{Y_SCALE} m); omega = (theta_ref - theta)/{TAU} s clipped to "
            f"|omega| <= {OMEGA_MAX} rad/s and theta in [-pi/8, pi/8]; done when |y - Y| < {Y_TOL} m and "
            f"|theta| < {THETA_TOL} rad")


def steering_rate(y: float, theta: float, target_y: float, h: float) -> float:
    """The turn rate omega [rad/s] of the steering profile (module docstring, item 5)."""
    ref = THETA_MAX * math.tanh((target_y - y) / Y_SCALE)
    omega = max(-OMEGA_MAX, min(OMEGA_MAX, (ref - theta) / TAU))
    lo, hi = (-THETA_MAX - theta) / h, (THETA_MAX - theta) / h
    return max(lo, min(hi, omega))

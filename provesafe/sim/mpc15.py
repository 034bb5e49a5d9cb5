"""MPC (15) in the simulator: the constraint to c^l of the lane-change MPC, evaluated for first moves."""

from __future__ import annotations

import random
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

from ..ball import rmin
from ..claims import lane_change
from ..compile import exact_function, numpy_function, to_fraction
from ..errors import InvalidVariant
from ..mpc import largest_true
from ..setting import Setting
from .monitors import FLOAT_TOL


@dataclass(eq=False)
class FixedObstacle:
    """MPC (15)'s c^l constraint x_t(c^l) - x_{t+(k+1)h} >= d_s(v_{t+kh}, a_min), x_t(c^l) held fixed [m], for
    the plan "first move u, then maximal braking" (``claims.lane_change.cl_first_move_margins``).

    The exact path evaluates the claim itself; the float path is a vectorised form of the same margins (d_s
    from the claims, the plan max(0, u + k a h)), checked against the claim at exact points when it is built
    (``build``)."""

    ds: Callable[..., Any]
    a: float
    h: float
    N: int
    exact: Callable[..., Any]

    @classmethod
    def build(cls, setting: Setting) -> FixedObstacle:
        protocol, params, interp = setting.protocol, setting.params, setting.interpretation
        subs = params.subs("iv")
        N = params.horizon
        ds_np = numpy_function(lane_change.ds_lane(protocol, interp).xreplace(subs), ["v"])
        margins = [m.xreplace(subs) for m in lane_change.cl_first_move_margins(protocol, interp, N).values()]
        fns = [exact_function(m, ["u", "gap"]) for m in margins]
        a = subs[lane_change.lane_a(interp)]
        out = cls(ds_np, float(a), float(params.h), N, lambda u, gap: rmin([to_fraction(f(u, gap)) for f in fns]))
        out.check()
        return out

    def check(self, samples: int = 3) -> None:
        """The float margin equals the claim's at exact points (as ``mpc.model`` checks its decomposition)."""
        rng = random.Random(4321)
        for _ in range(samples):
            uu, gg = Fraction(rng.randint(0, 400), 10), Fraction(rng.randint(0, 2000), 10)
            ref = self.exact(uu, gg)
            mine = float(self.margin(np.array([[float(uu)]]), np.array([[float(gg)]]))[0, 0])
            if abs(mine - float(ref)) > 1e-9 * (1 + abs(float(ref))):
                raise InvalidVariant(f"internal: MPC (15)'s c^l margins disagree with claims.lane_change ({mine} vs "
                                     f"{float(ref)} at u={uu}, gap={gg})")

    def margin(self, u: np.ndarray, gap: np.ndarray) -> np.ndarray:
        plan = np.maximum(0.0, u[..., None] + np.arange(self.N) * (self.a * self.h))
        cum = np.cumsum(plan, axis=-1) * self.h
        return (gap[..., None] - cum - np.asarray(self.ds(plan), dtype=float)).min(axis=-1)

    def largest(self, lo: float, hi: float, gap: float) -> float:
        g = np.array([[gap]])
        return float(largest_true(lambda u: self.margin(u, g) >= -FLOAT_TOL, np.array([lo]), np.array([hi]))[0])

    def margin_exact(self, u: Fraction, gap: Any) -> Any:
        """``margin`` for one first move u, exactly: the claim's margins (an enclosure when *gap* is a
        ``ball.Ball``) [m]."""
        return self.exact(u, gap)

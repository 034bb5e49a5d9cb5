"""Nearsighted human drivers (HVs) that keep to the HV rule of Section II (single lane).

"HVs follow their lead vehicles with separation distance larger than D0_s(v_{t-h}, v^Lead_{t-h},
a^h_min)" -- the rule table row ``single.hv``. An HV does not know what its leader does in the
coming slot; it assumes the leader brakes with the rule's deceleration (a^h_min), w = max(0, vL + a h),
and allows itself the speeds u with

    gap + (w - u) h >= D(u, w)                    (the rule at t+h; distance from the protocol)

The allowed speeds are [lower, u_rule] (D is non-decreasing in own speed; checked through the MPC
model's monotonicity flag). The margin is ``claims.hv_rule_margin``, composed there, not here. A
pluggable behaviour commands an acceleration inside that range: the nominal driver tracks a desired
speed; an adversary supplies segments (``Scenario.hv_actions``) or a callback (``hv_policy``). If no
speed keeps to the rule, the HV brakes maximally and the simulator reports an ``hv-rule`` violation.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
import sympy as sp

from .. import claims
from ..compile import exact_function, numpy_function, to_fraction
from ..interpretations import Interpretation
from ..kinematics import speed_bounds, speed_bounds_steps
from ..mpc import build_model, largest_true, largest_true_exact
from ..params import Params
from ..protocol import Protocol
from ..setting import Setting


@dataclass(frozen=True)
class HVContext:
    """What an HV policy sees at *step*: own speed v, leader speed vL [m/s], gap [m]; the physical
    speed range [lower, upper] and the largest speed its rule allows, rule_upper (None: no leader)."""

    step: int
    vehicle: int
    v: Any
    vL: Any
    gap: Any
    lower: Any
    upper: Any
    rule_upper: Any
    exact: bool


HVPolicy = Callable[[HVContext], Any]
"""Returns a commanded acceleration [m/s^2] (clipped into the rule), or None for the default behaviour."""


@dataclass(eq=False)
class HVRule:
    """The compiled single-lane HV rule margin m(u, vL, gap) [m] (see the module docstring)."""

    rule_key: str
    expr: sp.Expr
    h: Fraction
    a_min: Fraction
    a_max: Fraction
    v_max: Fraction

    @functools.cached_property
    def _np(self) -> Callable[..., Any]:
        return numpy_function(self.expr, ["u", "vL", "gap"])

    @functools.cached_property
    def _ex(self) -> Callable[..., Any]:
        return exact_function(self.expr, ["u", "vL", "gap"])

    def margin(self, u: Any, vL: Any, gap: Any) -> np.ndarray:
        return np.broadcast_to(np.asarray(self._np(np.asarray(u, float), np.asarray(vL, float),
                                                   np.asarray(gap, float)), dtype=float),
                               np.broadcast_shapes(np.shape(u), np.shape(vL), np.shape(gap)))

    def margin_exact(self, u: Any, vL: Any, gap: Any) -> Any:
        return to_fraction(self._ex(u, vL, gap))

    def bounds(self, v: Any) -> tuple[Any, Any]:
        """Physical speed range of the HV for the next slot, eqs. (3)-(4) [m/s]."""
        if isinstance(v, Fraction):
            r = speed_bounds(v, self.a_min, self.a_max, self.v_max, self.h)
        else:
            r = speed_bounds_steps(v, float(self.a_min * self.h), float(self.a_max * self.h), float(self.v_max))
        return r.lower, r.upper

    def max_speed(self, v: np.ndarray, vL: np.ndarray, gap: np.ndarray) -> np.ndarray:
        """u_rule per HV (floats; NaN: not even maximal braking keeps to the rule)."""
        lo, hi = self.bounds(np.asarray(v, dtype=float))
        vL, gap = np.asarray(vL, dtype=float), np.asarray(gap, dtype=float)
        return largest_true(lambda u: self.margin(u, vL[:, None], gap[:, None]) >= 0, lo, hi)

    def max_speed_exact(self, v: Fraction, vL: Fraction, gap: Fraction) -> Fraction | None:
        lo, hi = self.bounds(Fraction(v))
        return largest_true_exact(lambda u: self.margin_exact(u, vL, gap) >= 0, lo, hi)


def hv_rule(protocol: Protocol, interp: Interpretation | None, params: Params,
            rule_key: str = "single.hv") -> HVRule:
    """The HV rule *rule_key* (``claims.hv_rule_margin``) compiled for *params*; one per setting."""
    setting = Setting.of(protocol, params, interp)
    return setting.compiled("hv-rule", rule_key, build=lambda: _build_hv_rule(setting, rule_key))


def _build_hv_rule(setting: Setting, rule_key: str) -> HVRule:
    protocol, params, interp = setting.protocol, setting.params, setting.interpretation
    model = build_model(protocol, rule_key, interp, params, 1, cls="hv")  # monotonicity check
    if not model.monotone:
        raise ValueError(f"rule {rule_key}: the distance is not monotone in the own speed")
    expr = claims.hv_rule_margin(protocol, rule_key, interp).xreplace(params.subs("hv"))
    return HVRule(rule_key, expr, params.h, params.hv.a_min, params.hv.a_max, params.hv.v_max)


def nominal_accel(v: Any, desired: Any, a_min: Any, a_max: Any, h: Any) -> Any:
    """The nominal driver: reach the desired speed as fast as the car allows (m/s^2)."""
    return max(a_min, min(a_max, (desired - v) / h))

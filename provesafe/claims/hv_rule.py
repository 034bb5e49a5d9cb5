"""The rule an HV keeps (Rule for HVs in single lane traffic; multi-lane rows ``multi.hv*``) as a margin.

An HV is nearsighted: it does not know what its leader will do in the coming slot, so it assumes the
leader brakes with the rule's deceleration a (a^h_min), w = max(0, vL + a h), and allows itself every speed
u with

    gap + (w - u) h - D(u, w) >= 0          (the rule's distance kept at t+h)

where D is the rule row's distance (``Protocol.rule_distance``). The simulator's HV driver takes its
allowed speeds from this margin; nothing else composes it.
"""

from __future__ import annotations

import sympy as sp

from ..interpretations import Interpretation
from ..protocol import Protocol
from ..vocabulary import SYM
from .rules import rule_braking
from .single_lane import initial_distance, u

vL, gap, h = SYM["vL"], SYM["gap"], SYM["h"]


def assumed_leader_speed(protocol: Protocol, rule_key: str) -> sp.Expr:
    """The leader speed over the coming slot an HV assumes: max(0, vL + a h), a the rule's braking [m/s]."""
    return sp.Max(0, vL + rule_braking(protocol, rule_key) * h)


def hv_rule_margin(protocol: Protocol, rule_key: str, interp: Interpretation) -> sp.Expr:
    """The HV rule margin m(u, vL, gap) [m] of row *rule_key* (module docstring); parameters symbolic."""
    w = assumed_leader_speed(protocol, rule_key)
    return gap + (w - u) * h - initial_distance(protocol, rule_key, interp, speed=u, lead_speed=w)

"""Which vehicle keeps a row of the rule table, and with which braking (the one place engines ask).

The rule table (``Protocol.rules``) is keyed ``<scope>.<class>[.<case>]``: ``single.iv.follower-hv``,
``multi.hv.processing``, ... The class is the vehicle that keeps the row (whose a_max and v_max its
claims take); the braking is the rule's ``a`` (``a_i`` or ``a_h``), the deceleration of its plan.
"""

from __future__ import annotations

import sympy as sp

from ..protocol import Protocol
from ..vocabulary import SYM

CLASSES = ("iv", "hv")


def rule_class(rule_key: str) -> str:
    """The class (``iv`` or ``hv``) of the vehicle that keeps the row *rule_key* (its second component)."""
    parts = rule_key.split(".")
    if len(parts) >= 2 and parts[1] in CLASSES:
        return parts[1]
    return "iv"  # rows added for MPC (15) (``lane.cj``) are kept by the lane-changing IV


def rule_braking(protocol: Protocol, rule_key: str) -> sp.Symbol:
    """The deceleration symbol the rule's vehicle plans with (``a_i`` or ``a_h``)."""
    return SYM[protocol.rule(rule_key).a]


def class_braking(cls: str) -> sp.Symbol:
    """The most rapid deceleration of a vehicle class: a^i_min or a^h_min."""
    return SYM["a_h"] if cls == "hv" else SYM["a_i"]

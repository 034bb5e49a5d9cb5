"""The boundaries of the paper's model as claims: how hard a leader may brake, and who plans with an MPC.

The paper's model (Sections II-III): an HV brakes at most with a^h_min (its most rapid deceleration); an IV
brakes at most with its rule row's ``a`` -- in single lane an IV followed by an HV "can only brake with
a^h_min" (Theorem 2 (ii), row ``single.iv.follower-hv``), in multi-lane traffic the following protocol picks the
row by the leader only unless ``multi.iv-hv-behind=d1``; HVs drive by the HV rule, never by an MPC.
Behaviour outside this model is a named reading (``model.leader=hardest``: every leader may brake with
a^i_min; ``model.hv-mpc=mpc``: an HV plans with MPC (5) like an IV). The engines ask here which leader
braking and which MPC claims are in the model, so the paper's model is the default and the out-of-model
behaviour is still reported, under its reading's name.
"""

from __future__ import annotations

from ..interpretations import Interpretation
from ..protocol import Protocol

HV_ROWS = ("single.hv", "multi.hv", "multi.hv.processing")
"""Rule-table rows kept by an HV (the HV rule), not by an MPC."""

HV_LED_ROWS = ("multi.iv.leader-hv",)
"""Rows whose leader is an HV by definition (it brakes at most with a^h_min)."""


def _hardest(names: set[str]) -> str:
    return "a_i" if "a_i" in names else "a_h"


def _iv_rows_followed_by_hv(protocol: Protocol, scope: str, interp: Interpretation) -> set[str]:
    """The rows an IV keeps when an HV follows it (every leader class, yielding or not in multi-lane traffic)."""
    out = set()
    for leader in (None, "iv", "hv"):
        if scope == "single":
            out.add(protocol.rule_key("single", "iv", leader, "hv", interp))
        else:
            for yielding in (False, True):
                out.add(protocol.rule_key("multi", "iv", leader, "hv", interp, yielding=yielding))
    return {k for k in out if k in protocol.rules}


def hv_leader_brake(protocol: Protocol, rule_key: str, interp: Interpretation) -> str:
    """The hardest braking (``a_i`` / ``a_h``) of the leader of an HV keeping row *rule_key*, in the paper's model:
    the leader is an HV (a^h_min) or an IV followed by this HV, which brakes with the ``a`` of the row it keeps
    then (single lane: Theorem 2 (ii); multi-lane: the row ``Protocol.rule_key('multi', 'iv', ., 'hv')`` picks,
    so under ``multi.iv-hv-behind=literal`` an IV followed by an HV may brake with a^i_min). ``model.leader=hardest``:
    a^i_min (outside the model)."""
    if interp.get("model.leader") == "hardest":
        return "a_i"
    scope = "single" if rule_key.startswith("single.") else "multi"
    brakes = {protocol.rule(k).a for k in _iv_rows_followed_by_hv(protocol, scope, interp)} | {"a_h"}
    return _hardest(brakes)


def model_leader_brakes(protocol: Protocol, rule_key: str, interp: Interpretation) -> tuple[str, ...]:
    """The leader brakings (``a_i``, ``a_h``) in the paper's model for a vehicle keeping row *rule_key*: an HV's
    leader per ``hv_leader_brake`` (without the reading); the leader of an ``HV_LED_ROWS`` row is an HV (a^h_min);
    any other row's leader may be an IV followed by an IV (a^i_min) or an HV."""
    if rule_key in HV_ROWS:
        return tuple(sorted({hv_leader_brake(protocol, rule_key, _in_model(interp)), "a_h"}))
    if rule_key in HV_LED_ROWS:
        return ("a_h",)
    return ("a_h", "a_i")


def leader_brakes(protocol: Protocol, rule_key: str, interp: Interpretation) -> tuple[str, ...]:
    """The leader brakings an engine should examine for row *rule_key* under *interp*: those of the paper's model
    (``model.leader=model``), or the others -- the out-of-model ones (``model.leader=hardest``), so that every
    leader braking is examined under exactly one reading and an out-of-model one is reported under its name."""
    inside = model_leader_brakes(protocol, rule_key, interp)
    if interp.get("model.leader") == "hardest":
        return tuple(a for a in ("a_h", "a_i") if a not in inside)
    return inside


def mpc_in_model(rule_key: str, interp: Interpretation) -> bool:
    """Whether MPC (5) claims apply to the vehicle keeping row *rule_key*: always for an IV; for an HV only under
    ``model.hv-mpc=mpc`` (outside the paper's model: HVs drive by the HV rule)."""
    return rule_key not in HV_ROWS or interp.get("model.hv-mpc") == "mpc"


def _in_model(interp: Interpretation) -> Interpretation:
    return Interpretation({**interp.choices, "model.leader": "model"})

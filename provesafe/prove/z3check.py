"""z3 (nonlinear real arithmetic) as a second opinion on a Claim, reported beside the exact verdict.

The claim's constraints and the negation of its margins are handed to z3; ``unsat`` means z3
finds the claim true, ``sat`` that it finds a violation. Never used instead of the exact check.
"""

from __future__ import annotations

from typing import Any

import sympy as sp

from ..claims import Claim


def available() -> bool:
    try:
        import z3  # noqa: F401
    except ImportError:
        return False
    return True


def _to_z3(e: sp.Basic, env: dict[str, Any]) -> Any:
    import z3

    if isinstance(e, sp.Symbol):
        return env[e.name]
    if isinstance(e, sp.Rational):
        return z3.RealVal(f"{e.p}/{e.q}")
    if isinstance(e, sp.Add):
        out = _to_z3(e.args[0], env)
        for a in e.args[1:]:
            out = out + _to_z3(a, env)
        return out
    if isinstance(e, sp.Mul):
        out = _to_z3(e.args[0], env)
        for a in e.args[1:]:
            out = out * _to_z3(a, env)
        return out
    if isinstance(e, sp.Pow) and isinstance(e.exp, sp.Integer) and int(e.exp) > 0:
        b = _to_z3(e.base, env)
        out = b
        for _ in range(int(e.exp) - 1):
            out = out * b
        return out
    if isinstance(e, (sp.Max, sp.Min)):
        args = [_to_z3(a, env) for a in e.args]
        out = args[0]
        for a in args[1:]:
            out = z3.If(out >= a, out, a) if isinstance(e, sp.Max) else z3.If(out <= a, out, a)
        return out
    raise ValueError(f"no z3 translation for {type(e).__name__}")


def check(claim: Claim, *, strict: bool = False, timeout_ms: int = 10000) -> str:
    """'holds' (unsat), 'violated' (sat), or 'unknown' / 'error: ...' from z3."""
    import z3

    env = {str(s): z3.Real(str(s)) for s in claim.variables}
    s = z3.Solver()
    s.set("timeout", timeout_ms)
    try:
        for b in claim.constraints:
            ex = _to_z3(b.expr, env)
            s.add(ex > 0 if b.strict else ex >= 0)
        bad = [(_to_z3(m, env) <= 0) if strict else (_to_z3(m, env) < 0) for m in claim.margins.values()]
    except ValueError as exc:
        return f"error: {exc}"
    s.add(z3.Or(*bad))
    r = s.check()
    return {"sat": "violated", "unsat": "holds"}.get(str(r), "unknown")

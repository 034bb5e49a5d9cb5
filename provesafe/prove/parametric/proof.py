"""Prove a claim for every parameter set of a cell: every clause of every leaf gets a certificate.

On a leaf (a piece of the case split, ``pieces.Leaf``) a clause ``max_j d_j >= 0`` is proved by a
certificate (``certificate.find``) for one disjunct d_j, first on the leaf itself and then on the
leaf restricted to the other disjuncts being negative (the case in which d_j is needed); a leaf
with contradictory conditions is closed by an emptiness certificate. Every certificate is an
exact polynomial identity re-checked by expansion (``Certificate.holds``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import sympy as sp

from ...claims import Claim
from . import certificate as cert
from .pieces import Disjunct, Leaf, Unsupported, prepare, split
from .polys import Cond, xrep
from .space import Cell


@dataclass
class ClauseProof:
    margin: str
    disjunct: int
    certificate: cert.Certificate
    how: str  # 'direct' | 'case' | 'empty'

    def to_dict(self) -> dict[str, Any]:
        return {"margin": self.margin, "disjunct": self.disjunct, "how": self.how,
                "certificate": self.certificate.to_dict()}


@dataclass
class LeafProof:
    choices: list[str]
    proofs: list[ClauseProof] = field(default_factory=list)
    failed: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"piece": self.choices, "failed": self.failed, "clauses": [p.to_dict() for p in self.proofs]}


@dataclass
class PartProof:
    """Whether every leaf was proved, and the certificates (or the first failing leaf)."""

    proved: bool
    leaves: list[LeafProof]
    reason: str
    gap_bounds: list[str] = field(default_factory=list)
    margins: dict[str, str] = field(default_factory=dict)

    def n_certificates(self) -> int:
        return sum(len(lf.proofs) for lf in self.leaves)

    def all_hold(self) -> bool:
        """Re-check every certificate by exact expansion (independent of the search)."""
        return all(p.certificate.holds() for lf in self.leaves for p in lf.proofs)

    def to_dict(self) -> dict[str, Any]:
        return {"proved": self.proved, "reason": self.reason, "gap_bounds": self.gap_bounds,
                "margins": self.margins, "leaves": [lf.to_dict() for lf in self.leaves]}


def prove_clause(label: str, clause: list[Disjunct], leaf: Leaf, *, max_factors: int = 4) -> ClauseProof | None:
    for j, d in enumerate(clause):
        c = cert.find(d.expr, leaf.conds, strict=d.strict, max_factors=max_factors,
                      note=f"{label}: disjunct {j} ({d.origin})")
        if c is not None:
            return ClauseProof(label, j, c, "direct")
    if len(clause) > 1:
        for j, d in enumerate(clause):
            others = [Cond(-x.expr, not x.strict, f"not ({x.origin}: {sp.sstr(x.expr)[:60]} >= 0)")
                      for k, x in enumerate(clause) if k != j]
            c = cert.find(d.expr, [*leaf.conds, *others], strict=d.strict, max_factors=max_factors,
                          note=f"{label}: disjunct {j} where the others are negative")
            if c is not None:
                return ClauseProof(label, j, c, "case")
    return None


_CACHE: dict[tuple[Any, ...], PartProof] = {}


def prove_part(claim: Claim, strict: bool, cell: Cell, *, max_factors: int = 4) -> PartProof:
    """Try to prove *claim* (margins >= 0, > 0 when strict) for every parameter set in *cell* (remembered)."""
    from ..memo import claim_key
    key = (claim_key(claim), strict, cell, max_factors)
    if key not in _CACHE:
        if len(_CACHE) > 5000:
            _CACHE.clear()
        _CACHE[key] = _prove_part(claim, strict, cell, max_factors=max_factors)
    return _CACHE[key]


def _prove_part(claim: Claim, strict: bool, cell: Cell, *, max_factors: int = 4) -> PartProof:
    try:
        prep = prepare(claim, strict, cell.subs())
        leaves = split(prep, cell.all_conds())
    except (Unsupported, cert.NotPolynomial) as exc:
        return PartProof(False, [], f"outside the symbolic method: {exc}")
    bounds = [f"{lab}: gap {'>' if s else '>='} {sp.sstr(L)}" for L, s, lab in prep.gap_bounds]
    margins = {lab: sp.sstr(xrep(m, cell.subs())) for lab, m in claim.margins.items()}
    out: list[LeafProof] = []
    for leaf in leaves:
        lp = LeafProof(leaf.choices)
        out.append(lp)
        for label, clauses in leaf.clauses.items():
            for clause in clauses:
                p = prove_clause(label, clause, leaf, max_factors=max_factors)
                if p is None:
                    e = cert.empty(leaf.conds)
                    if e is not None:
                        lp.proofs = [ClauseProof(label, -1, e, "empty")]
                        break
                    lp.failed = (f"margin {label}: no certificate for any disjunct of "
                                 f"[{'; '.join(sp.sstr(d.expr)[:120] for d in clause)}]")
                    return PartProof(False, out, f"piece [{'; '.join(leaf.choices) or 'whole region'}]: {lp.failed}",
                                     bounds, margins)
                lp.proofs.append(p)
            if lp.proofs and lp.proofs[0].how == "empty":
                break
    return PartProof(True, out, f"every clause of all {len(out)} pieces has an exact certificate", bounds, margins)

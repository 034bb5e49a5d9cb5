"""Decide a part of an obligation over the parameter space: a partition into cells, each decided.

On a cell a part is *proved* (``proof.prove_part``: certificates for every piece), or *refuted* by
a family (``family``: conditions proved on the cell, replayed exactly at sampled parameter sets),
or split: a family valid only under an open condition c splits the cell into ``cell and c``
(where the family is checked again) and ``cell and not c`` (decided afresh). The recursion is
bounded; what is left is ``unknown`` with the reason. A partition whose cells are all decided is an
exact "holds exactly when" statement: the union of the proved cells, proved in both directions
(certificates where it holds, replayed families where it fails).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import sympy as sp

from ...params import Params
from ..engine import decide_part as per_set
from ..obligations import Part
from . import certificate as cert
from . import family as FA
from .polys import Cond, pretty
from .proof import PartProof, prove_part
from .space import Cell, d_min, sample

Builder = Callable[[Params], list[Part]]
_DEBUG = bool(os.environ.get("PROVESAFE_SYMBOLIC_DEBUG"))


@dataclass
class Region:
    """One cell of a part's partition and what was found there."""

    cell: Cell
    status: str  # proved | refuted | unknown
    reason: str
    proof: PartProof | None = None
    family: FA.Family | None = None
    lemma: Any = None  # horizon.Lemma for a part with one margin per horizon slot

    def to_dict(self) -> dict[str, Any]:
        return {"cell": self.cell.to_dict(), "status": self.status, "reason": self.reason,
                "proof": None if self.proof is None else self.proof.to_dict(),
                "family": None if self.family is None else self.family.to_dict(),
                "horizon_lemma": None if self.lemma is None else self.lemma.to_dict()}


@dataclass(frozen=True)
class Settings:
    samples: int = 6
    replays: int = 4
    depth: int = 3
    max_factors: int = 4
    seed: int = 0
    horizons: tuple[int, ...] = (1, 2, 10)
    include: tuple[Params, ...] = ()


def _point(rec: dict[str, Any]) -> dict[str, Fraction]:
    cx = rec["counterexample"]
    pt = {k: Fraction(v) for k, v in cx["state"].items()}
    for k, v in cx["actions"].items():
        if k == "follower_first_move_u":
            pt["u"] = Fraction(v)
        elif k == "leader_speed_w":
            pt["w"] = Fraction(v)
    return pt


def simple(c: Cond, *, terms: int = 6, height: int = 10 ** 4) -> bool:
    """Whether a family's open condition is simple enough to split the parameter space on: a polynomial with
    few terms and small coefficients (a condition from a family scaled to one sampled parameter set is not,
    and splitting on it would only carve out that family's neighbourhood)."""
    from .polys import NotPolynomial, polynomial, reduced
    if c.expr.has(sp.Max, sp.Min):
        return True  # a clip of the parameters: its pieces are simple
    try:
        p = reduced(polynomial(c.expr)[0])
    except NotPolynomial:
        return False
    coeffs = sp.Poly(p, *sorted(p.free_symbols, key=lambda x: x.name)).coeffs() if p.free_symbols else []
    return len(coeffs) <= terms and all(abs(int(q.p)) <= height and int(q.q) <= height for q in coeffs)


def _complement(c: Cond) -> tuple[Cond | None, bool]:
    """The negation of an open condition as a cell condition; (None, True) means 'd_min = 0'."""
    if c.strict and sp.expand(c.expr - d_min) == 0:
        return None, True
    return c.negated(), False


def _split_cells(cell: Cell, c: Cond) -> tuple[Cell, Cell]:
    neg, dz = _complement(c)
    inside = cell.with_(c)
    outside = cell.with_dmin_zero() if dz else cell.with_(neg)  # type: ignore[arg-type]
    return inside, outside


def families_in(part: Part, build: Builder, cell: Cell, st: Settings,
                known: list[FA.Family]) -> tuple[list[FA.Family], int]:
    """Families of *part* checked on *cell* (the known ones first, then lifted from per-set counterexamples),
    and the number of sampled parameter sets where the per-set engine refuted the part."""
    out: list[FA.Family] = []
    refuted = 0
    tried: list[FA.Point] = []
    for fam in known:
        state = {k: v for k, v in fam.state.items() if k != "gap"}
        if state in tried:
            continue
        tried.append(state)
        out.append(FA.check(part.claim, part.strict, part.name, fam.margin, state, cell))
    if any(f.valid for f in out):
        return out, 1
    samples = sample(cell, st.samples, seed=st.seed, include=st.include)
    cands: list[tuple[FA.Point, str, Params]] = []
    for p in samples:
        parts = [x for x in build(p) if x.name == part.name]
        if not parts:
            continue
        rec = per_set(parts[0], p)
        if rec["status"] != "refuted":
            continue
        refuted += 1
        pt = _point(rec)
        label = rec["counterexample"]["margin_label"]
        lifted = FA.lift(part.claim, part.strict, pt, p, part.cls)
        lifted = [x for x in lifted if FA.violates_at(part.claim, part.strict, label, x, FA.values(p, part.cls))]
        if not lifted:
            lifted = FA.snapped(part.claim, part.strict, label, pt, p, part.cls)
        for state in lifted:
            if state not in tried:
                tried.append(state)
                cands.append((state, label, p))
    # screen: a family valid on the cell violates the claim at every sampled parameter set of it (exact, fast);
    # the candidates violating at the most samples are checked symbolically first
    def score(c: tuple[FA.Point, str, Params]) -> int:
        return sum(FA.violates_at(part.claim, part.strict, c[1], c[0], FA.values(q, part.cls)) for q in samples)
    ranked = sorted(cands, key=lambda c: -score(c))
    for state, label, p in ranked[:4]:
        fam = FA.check(part.claim, part.strict, part.name, label, state, cell)
        fam.source = f"lifted from the per-set counterexample at a sampled parameter set ({p.to_dict()})"
        out.append(fam)
        if fam.valid:
            return out, refuted
    return out, refuted


Prover = Callable[[Cell], tuple[bool, str, PartProof | None, Any]]


def default_prover(part: Part, st: Settings) -> Prover:
    def run(cell: Cell) -> tuple[bool, str, PartProof | None, Any]:
        pr = prove_part(part.claim, part.strict, cell, max_factors=st.max_factors)
        return pr.proved, pr.reason, pr, None
    return run


_REGIONS: dict[tuple[Any, ...], list[Region]] = {}


def decide_on(part: Part, build: Builder, cell: Cell, st: Settings, *, depth: int = 0,
              known: list[FA.Family] | None = None, prover: Prover | None = None,
              can_prove: bool | None = None, prover_key: Any = None) -> list[Region]:
    """The partition of *cell* for one part (roles: 'all' proves and refutes, 'prove' proves, 'refute' refutes).

    *prover* replaces the certificate proof of the part's claim (e.g. a horizon lemma; *prover_key* names what
    it depends on); *can_prove* overrides the role's permission to prove. The partition is remembered per
    (claim, role, cell): readings that build an identical claim share it (its families were replayed with
    the first such reading's simulation)."""
    if depth == 0 and (prover is None or prover_key is not None):
        from ..memo import claim_key
        key = (claim_key(part.claim), part.strict, part.role, part.name, cell, prover_key, can_prove, st)
        if key not in _REGIONS:
            if len(_REGIONS) > 2000:
                _REGIONS.clear()
            _REGIONS[key] = _decide_on(part, build, cell, st, depth=depth, known=known, prover=prover,
                                       can_prove=can_prove)
        return _REGIONS[key]
    return _decide_on(part, build, cell, st, depth=depth, known=known, prover=prover, can_prove=can_prove)


def _decide_on(part: Part, build: Builder, cell: Cell, st: Settings, *, depth: int = 0,
               known: list[FA.Family] | None = None, prover: Prover | None = None,
               can_prove: bool | None = None) -> list[Region]:
    known = list(known or [])
    reasons = []
    if _DEBUG:
        print(f"[symbolic] {'  ' * depth}{part.name} on {cell.label()[:200]}", flush=True)
    if (cell.conds or cell.dmin_zero) and cert.empty(cell.all_conds(), max_factors=4) is not None:
        return []  # the cell is empty (its parameter conditions are contradictory)
    proves = part.role in ("all", "prove") if can_prove is None else can_prove
    fams: list[FA.Family] = []
    n_ref = 0
    if part.role in ("all", "refute"):
        fams, n_ref = families_in(part, build, cell, st, known)
        valid = [f for f in fams if f.valid]
        if valid:
            fam = valid[0]
            FA.replay(fam, build, _replay_params(cell, st), part.cls)
            if fam.replays and all(r["violated"] for r in fam.replays):
                return [Region(cell, "refuted", "a counterexample family, its conditions proved on the cell and "
                               f"replayed exactly at {len(fam.replays)} parameter sets", family=fam)]
            reasons.append("a family whose conditions are proved did not replay at every sampled parameter set "
                           "(engine bug: report it)")
    if proves and n_ref == 0:
        ok, why, proof, extra = (prover or default_prover(part, st))(cell)
        if ok:
            return [Region(cell, "proved", why, proof=proof, lemma=extra)]
        reasons.append(f"no proof: {why}")
    elif proves:
        reasons.append(f"not proved: the per-set engine refutes it at {n_ref} sampled parameter set(s) of the cell")
    if part.role in ("all", "refute") and not any(f.valid for f in fams):
        splittable = [f for f in fams if f.open and simple(f.open[0])]
        if splittable and depth < st.depth:
            fam = min(splittable, key=lambda f: len(f.open))
            inside, outside = _split_cells(cell, fam.open[0])
            kw: dict[str, Any] = {"prover": prover, "can_prove": can_prove}
            return (_decide_on(part, build, inside, st, depth=depth + 1, known=[fam, *known], **kw)
                    + _decide_on(part, build, outside, st, depth=depth + 1, known=known, **kw))
        if fams:
            why = "beyond the split depth" if splittable else "too intricate to split the parameter space on"
            reasons.append(f"the families found hold only under open conditions {why} "
                           f"({'; '.join(pretty(c) for c in fams[0].open)[:600]})")
        elif n_ref:
            reasons.append(f"the per-set engine refutes the part at {n_ref} sampled parameter set(s), but no "
                           "family was lifted from its counterexamples")
        else:
            reasons.append(f"no counterexample at {st.samples} sampled parameter sets of the cell")
    return [Region(cell, "unknown", "; ".join(reasons))]


def _replay_params(cell: Cell, st: Settings) -> list[Params]:
    out = []
    for i, N in enumerate(st.horizons):
        out += sample(cell, max(1, st.replays // len(st.horizons) + (1 if i == 0 else 0)), seed=st.seed + 101 + i,
                      horizon=N)
    return out[: max(st.replays, 1) + 2]

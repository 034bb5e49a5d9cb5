"""The report's stages: each runs one engine and returns rows, sections and figures.

This is the only place that knows the engines' entry points; the report and audit call
``run_stage``.
"""

from __future__ import annotations

import gzip
import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..interpretations import Interpretation
from ..params import Params
from ..protocol import Protocol
from ..verdict import write_atomic, write_json_atomic
from .render import Figure, Section
from .settings import Settings
from .verdicts import Row, rows_from


@dataclass
class StageOutcome:
    rows: list[Row] = field(default_factory=list)
    sections: list[Section] = field(default_factory=list)
    repairs: list[str] = field(default_factory=list)
    note: str = ""


def run_stage(name: str, protocol: Protocol, params: Params, interp: Interpretation | None, settings: Settings,
              root: Path) -> StageOutcome:
    fn = {"prove": prove_stage, "certify": certify_stage, "hunt": hunt_stage, "scenarios": scenario_stage}[name]
    return fn(protocol, params, interp, settings, root)


# -- prove -------------------------------------------------------------------------------------
def prove_stage(protocol: Protocol, params: Params, interp: Interpretation | None, settings: Settings,
                root: Path) -> StageOutcome:
    from ..prove import run_prove, write_proofs

    result = run_prove(protocol, params, interp, obligations=list(settings.obligations) or None)
    paths = write_proofs(result, root / "proofs")
    by_id = {}
    for p in paths:
        if p.suffix == ".md":
            by_id[p.stem] = p.relative_to(root).as_posix()
    evidence = {i: by_id.get(r.id, "") for i, r in enumerate(result.results)}
    rows = rows_from(result, evidence)
    c = result.counts()
    text = (f"{len(result.results)} obligation/reading pairs decided by exact symbolic and rational arithmetic: "
            + ", ".join(f"{n} {k}" for k, n in c.items() if n) + ". Each refuted verdict carries a counterexample "
            "replayed in exact rational arithmetic by a simulation that shares no code with the derivation.")
    return StageOutcome(rows, [Section("prove: exact decisions", text)], note=text[:80])


# -- certify -----------------------------------------------------------------------------------
def certify_stage(protocol: Protocol, params: Params, interp: Interpretation | None, settings: Settings,
                  root: Path) -> StageOutcome:
    from ..certify.certificate import certificate
    from ..certify.figures import heatmaps
    from ..certify.run import certify

    reading = interp if interp is not None else Interpretation()
    result = certify(protocol, params, reading, cells=settings.certify_cells, depth=settings.certify_depth,
                     keep_cells=True)
    cert = certificate(result)
    result.meta.pop("_outcomes", None)
    cert_rel = f"certify/{params.name}.certificate.json.gz"
    write_atomic(root / cert_rel, gzip.compress(json.dumps(cert, sort_keys=False).encode("utf-8"), mtime=0))
    figures = [Figure(Path(path).relative_to(root).as_posix(),
                      "certify: braking-feasible verdict and margin lower bound over (v, vL) at the boundary gap")
               for path in heatmaps(cert, root / "figures")]
    rows = rows_from(result, {i: cert_rel for i in range(len(result.results))})
    for row in rows:
        physical_search(protocol, params, row)
    rows.append(solver_agreement_row(result, cert_rel))
    c = result.counts()
    text = (f"{len(result.results)} claim/rule/leader triples under the reading '{reading.name}' over the whole box "
            "of speeds [0, v_max]^2 (and admissible actions), cells bounded with outward-rounded interval arithmetic "
            "and exact rational case splits, refutations replayed exactly: "
            + ", ".join(f"{n} {k}" for k, n in c.items() if n) + f". Certificate (re-check with `provesafe certify "
            f"--check`): {cert_rel}. Other readings: `provesafe certify` without --interpretation.")
    return StageOutcome(rows, [Section("certify: sound certificates over boxes", text, figures)], note=text[:80])


def _is_physical(state: dict[str, Any], params: Params) -> bool:
    from fractions import Fraction

    vmax = max(params.iv.v_max, params.hv.v_max)
    vals = {k: Fraction(str(x)) for k, x in state.items()}
    if any(not 0 <= vals[k] <= vmax for k in ("v", "vL", "u", "w") if k in vals):
        return False
    return not ("gap" in vals and vals["gap"] <= 0)


def physical_search(protocol: Protocol, params: Params, row: Row) -> None:
    """A refuted certify row whose counterexample is not physical (gap <= 0): keep a physical one among those
    the engine replayed, else re-decide the claim exactly with gap > 0 (``prove.decide``) and replay the point
    exactly on the claim. Records ``physical_cx`` or ``physical = False`` in ``row.extra`` and says so in the
    reason."""
    res = row.extra.get("result")
    cx = getattr(res, "counterexample", None)
    if row.verdict != "refuted" or not isinstance(cx, dict) or _is_physical(cx.get("state") or {}, params):
        return
    ev = getattr(res, "evidence", None) or {}
    for other in ev.get("counterexamples") or []:
        if _is_physical(other.get("state") or {}, params):
            row.extra["physical_cx"] = other
            row.reason += "; a physical counterexample (gap > 0) among the replayed ones: " + ", ".join(
                f"{k}={x}" for k, x in other["state"].items())
            return
    from ..certify.margins import build_problem
    from ..claims import Bound, Claim
    from ..compile import exact_function
    from ..prove.decide import GAP, decide, gap_for

    try:
        problem = build_problem(protocol, params, row.id.split("/", 1)[0], ev.get("rule_key", ""),
                                Interpretation(row.interpretation), ev.get("leader"))
    except Exception as exc:  # the problem cannot be rebuilt: say so, keep the verdict
        row.reason += f"; the counterexample has gap <= 0 and no physical one was searched ({type(exc).__name__})"
        return
    base = problem.replay
    claim = Claim(base.id, base.statement, base.variables, (*base.constraints, Bound(GAP, "gap > 0 (physical)", True)),
                  base.margins, base.gap_hypothesis, base.source, base.depends_on, list(base.notes))
    dec = decide(claim)
    if dec.status == "proved":
        row.extra["physical"] = False
        row.reason += ("; ONLY NON-PHYSICAL states violate it: with gap > 0 added, the claim is proved exactly "
                       f"({dec.reason})")
        return
    if dec.status != "violated" or dec.point is None:
        row.reason += f"; the counterexample has gap <= 0; a physical one was not decided ({dec.reason})"
        return
    point = dict(dec.point)
    found = gap_for(claim, point)
    if found is None:
        row.reason += "; the counterexample has gap <= 0; the physical search found no violating gap"
        return
    point["gap"] = found[0]
    names = [str(v) for v in claim.variables]
    args = [point[n] for n in names]
    values = [(b, exact_function(b.expr, names)(*args)) for b in claim.constraints]
    ok = all(x > 0 if b.strict else x >= 0 for b, x in values)
    bad = {lab: exact_function(m, names)(*args) for lab, m in claim.margins.items()}
    label, value = min(bad.items(), key=lambda kv: kv[1])
    if not ok or value >= 0:
        row.reason += "; the counterexample has gap <= 0; the physical point did not replay (not used)"
        return
    from ..params import fstr

    row.extra["physical_cx"] = {"state": {k: fstr(x) for k, x in point.items()}, "margin": label,
                                "value": fstr(value)}
    row.reason += ("; a physical counterexample (gap > 0), decided exactly and replayed on the claim: "
                   + ", ".join(f"{k}={fstr(x)}" for k, x in point.items()) + f", {label} margin {fstr(value)} m")


def solver_agreement_row(result: Any, evidence: str) -> Row:
    """MPC (5) solved by cvxpy/Clarabel at the certify cells' representatives against the exact feasibility test
    (the maximal-braking plan, exact rationals): refuted when the solver calls a state infeasible although the
    exact plan is feasible there (the plan is the exact witness); else unknown (a sample is not a proof)."""
    states = agree = unknown = 0
    dis: list[dict[str, Any]] = []
    for r in result.results:
        cc = (r.evidence or {}).get("crosscheck") or {}
        if "states" not in cc or not str(r.id).startswith("braking-feasible"):
            continue
        states += int(cc.get("states", 0))
        agree += int(cc.get("agree", 0))
        unknown += int(cc.get("solver_unknown", 0))
        dis += [{**d, "problem": r.id.split("[", 1)[0]} for d in (r.evidence or {}).get("solver_disagreements", [])]
    claim = ("MPC (5) solved by cvxpy/Clarabel agrees with the exact feasibility test (the maximal-braking plan in "
             "exact rationals) at every cross-check state")
    wrong = [d for d in dis if d.get("exact_braking_plan") == "feasible"]
    if wrong:
        d = wrong[0]
        at = ", ".join(f"{k}={x}" for k, x in d["state"].items())
        reason = (f"{len(wrong)} of {states} states: the solver says '{d.get('solver')}' but the maximal-braking plan "
                  f"is feasible exactly, e.g. {d['problem']} at {at}")
        row = Row("certify", "certify.solver-agreement", claim, {}, "refuted", reason, evidence)
        row.extra["physical_cx"] = {"state": d["state"], "margin_label": "solver infeasible, exact plan feasible",
                                    "margin": None}
        return row
    reason = (f"agrees at {agree} of {states} states ({unknown} solver answers inaccurate/unknown, "
              f"{len(dis)} other disagreement(s)); a sample, not a proof")
    return Row("certify", "certify.solver-agreement", claim, {}, "unknown", reason, evidence)


# -- hunt --------------------------------------------------------------------------------------
def hunt_stage(protocol: Protocol, params: Params, interp: Interpretation | None, settings: Settings,
               root: Path) -> StageOutcome:
    from ..hunt import hunt
    from ..hunt.strategies import KINDS, MULTI_LANE_KINDS

    single = [k for k in KINDS if k not in MULTI_LANE_KINDS]
    # Multi-lane worlds hunt into their own folder: the replay phase of one hunt must not mark a property
    # as known because of the other hunt's files.
    out_sl, out_ml = root / "counterexamples", root / "counterexamples-multi-lane"
    ignored: list[str] = []
    seeded_sl = seed_known(settings.known_dir, protocol, out_sl, multi_lane=False, ignored=ignored)
    seeded_ml = seed_known(settings.known_dir, protocol, out_ml, multi_lane=True, ignored=ignored)
    res = hunt(protocol, params, interp, max_examples=settings.hunt_examples, seed=settings.seed,
               out_dir=out_sl, scenario_kinds=single)
    res_ml = hunt(protocol, params, interp, max_examples=settings.hunt_examples, seed=settings.seed,
                  out_dir=out_ml, scenario_kinds=list(MULTI_LANE_KINDS))
    a = hunt_rows(res, root, "single lane", known=(settings.known_dir, seeded_sl))
    b = hunt_rows(res_ml, root, "multi-lane", prefix="hunt.multi-lane.", known=(settings.known_dir, seeded_ml))
    sections = a.sections + b.sections
    rejected = ignored + [f"{s.path}: {s.result.message}" for r in (res, res_ml) for s in r.stored.stored
                          if s.result is not None and s.result.reproduces is False and not s.result.hypotheses]
    rejected += [f"{s.path}: the replayed violation differs from the recorded one ({'; '.join(s.result.mismatch)})"
                 for r in (res, res_ml) for s in r.stored.stored
                 if s.result is not None and s.result.reproduces and s.result.mismatch]
    if rejected and sections:
        shown = "; ".join(rejected[:10]) + (f"; and {len(rejected) - 10} more" if len(rejected) > 10 else "")
        sections[0].text += (f" Ignored {len(rejected)} stored file(s) of {settings.known_dir}/ that do not hold "
                             f"as counterexamples (they count for nothing): {shown}.")
    return StageOutcome(a.rows + b.rows, sections, note=a.note)


def _is_multi_lane_file(doc: dict[str, Any]) -> bool:
    kind = str((doc.get("found") or {}).get("scenario_kind") or "")
    if kind:
        return kind.startswith("ml-")
    vehicles = (doc.get("scenario") or {}).get("vehicles") or []
    return (len({v.get("lane", 0) for v in vehicles}) > 1
            or any(v.get("target_lane") is not None for v in vehicles))


def seed_known(known_dir: str | None, protocol: Protocol, out: Path, *, multi_lane: bool,
               ignored: list[str] | None = None) -> int:
    """Copy the stored counterexamples of *protocol* (by id; the hunt's replay phase checks the definition
    hash and replays each exactly) from *known_dir* into the hunt folder *out*, single-lane or multi-lane ones
    only; the number copied. A file that fails validation (not JSON, schema, outside the model) is never
    copied: it is added to *ignored* as ``"<path>: <reason>"``."""
    from ..errors import ProvesafeError
    from ..hunt.counterexample import load_counterexample

    if not known_dir:
        return 0
    src = Path(known_dir) / protocol.id
    if not src.is_dir():
        return 0
    n = 0
    for path in sorted(src.glob("*/*.json")):
        try:
            doc = json.loads(path.read_text())
        except (OSError, ValueError, RecursionError):
            doc = None
        if isinstance(doc, dict) and _is_multi_lane_file(doc) != multi_lane:
            continue
        try:
            load_counterexample(path)
        except ProvesafeError as exc:
            if ignored is not None:
                ignored.append(f"{path}: {exc.message}" + (f" ({exc.field})" if exc.field else ""))
            continue
        dst = out / protocol.id / path.parent.name
        dst.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, dst / path.name)
        png = path.with_suffix(".png")
        if png.exists():
            shutil.copyfile(png, dst / png.name)
        n += 1
    return n


MULTI_LANE_ONLY = ("lane.a", "multi.hv-distance", "multi.iv-hv-behind", "cstar", "lemma2.sign")
"""Ambiguities only the multi-lane world reads (lemma2.sign: condition (iv)'s T)."""


def world_readings(interp: Interpretation, *, multi_lane: bool) -> dict[str, str]:
    """The reading of every ambiguity the simulator of a world reads (the hunt's rows name them all)."""
    from ..interpretations import AMBIGUITIES

    used = [a.id for a in AMBIGUITIES.values()
            if ({"simulate", "hunt"} & set(a.affects) or a.id in MULTI_LANE_ONLY)
            and (multi_lane or a.id not in MULTI_LANE_ONLY)]
    return {a: interp.get(a) for a in sorted(used)}


def hunt_rows(res: Any, root: Path, world: str = "", prefix: str = "hunt.",
              known: tuple[str | None, int] = (None, 0)) -> StageOutcome:
    """Rows of a HuntResult: ``refuted`` for an exactly replayed violation, else ``unknown`` with how much
    was searched (the hunter never says safe). world: a label for the section ("single lane", ...);
    prefix: of the row ids."""
    info = res.to_dict()
    reading = world_readings(Interpretation.parse(info.get("interpretation", "default")), multi_lane="multi" in world)
    rows: list[Row] = []
    figures: list[Figure] = []
    for prop, p in sorted(info.get("properties", {}).items()):
        claim = (f"no simulated {world + ' ' if world else ''}run from the theorems' hypotheses violates '{prop}'")
        searched = (f"{p.get('examples', 0)} examples, {p.get('simulations', 0)} simulations, "
                    f"{p.get('slots', 0):,} slots")
        rel = ""
        if p.get("file"):
            f = Path(p["file"]).resolve()
            if f.is_relative_to(root.resolve()):
                rel = f.relative_to(root.resolve()).as_posix()
                png = f.with_suffix(".png")
                if png.exists():
                    figures.append(Figure(png.relative_to(root.resolve()).as_posix(),
                                          f"hunt: counterexample to '{prop}' ({f.name})"))
        if p.get("status") in ("new", "known"):
            cx_doc = p.get("counterexample") or {}
            how = ("violation confirmed by the exact replay, interval arithmetic for the turning vehicle's pose"
                   if (cx_doc.get("violation") or {}).get("margin_bounds") is not None
                   else "violation replayed exactly")
            rows.append(Row("hunt", f"{prefix}{prop}", claim, reading, "refuted",
                            f"{how}: {p.get('message', '')} (found after {searched})", rel, {"cx_doc": cx_doc}))
        elif p.get("status") == "float-only":
            rows.append(Row("hunt", f"{prefix}{prop}", claim, reading, "unknown",
                            f"a float run violated it but the exact replay did not confirm it; {searched}"))
        else:
            best = p.get("best_margin")
            rows.append(Row("hunt", f"{prefix}{prop}", claim, reading, "unknown",
                            f"no violation found in {searched}; smallest margin reached "
                            f"{'n/a' if best is None else f'{best:.6g} m'} (a bounded search, not a proof)"))
    text = (f"Hypothesis searched {info.get('simulations', 0)} simulations ({info.get('slots', 0):,} slots; "
            f"seed {info.get('seed')}, at most {info.get('max_examples')} examples per property, scenario kinds "
            f"{', '.join(info.get('scenario_kinds', []))}), targeting the smallest margin and shrinking what it "
            "found. A violation is written only after an exact rational replay reproduces it."
            + (f" First replayed: {known[1]} stored counterexample file(s) of this protocol from {known[0]}/ "
               "(a stored file counts only if it still reproduces exactly)." if known[0] else
               " No stored counterexamples were replayed (none given)."))
    title = "hunt: adversarial search through the simulator" + (f" ({world})" if world else "")
    return StageOutcome(rows, [Section(title, text, figures[:6])],
                        note=text[:80])


# -- scenarios ---------------------------------------------------------------------------------
def scenario_stage(protocol: Protocol, params: Params, interp: Interpretation | None, settings: Settings,
                   root: Path) -> StageOutcome:
    from ..sim import scenarios

    figures: list[Figure] = []
    texts = []
    for name in ("fig4", "fig5"):
        res = scenarios.run_named(name, protocol, params, interp, short=settings.short_scenarios,
                                  out_dir=root / "figures")
        texts.append(res.summary)
        for path, caption in res.figures:
            figures.append(Figure(Path(path).relative_to(root).as_posix(), caption))
        data = res.to_dict()
        data["figures"] = [{"path": Path(f["path"]).relative_to(root).as_posix(), "caption": f["caption"]}
                           for f in data.get("figures", [])]
        write_json_atomic(root / "scenarios" / f"{name}.json", data)
    return StageOutcome([], [Section("Section IV scenarios (Fig. 4, Fig. 5)", " ".join(texts), figures)],
                        note="fig4, fig5")


def fig4_throughput(report_dir: Path) -> Any:
    """The Fig. 4 throughput curve (IV share -> throughput) of a built report, for an audit; None when the
    report ran without its scenarios stage."""
    path = Path(report_dir) / "scenarios" / "fig4.json"
    if not path.exists():
        return None
    return json.loads(path.read_text()).get("throughput")


def copy_tree(src: Path, dst: Path) -> None:
    if src.exists():
        shutil.copytree(src, dst, dirs_exist_ok=True)


def load_json(path: Path) -> Any:
    return json.loads(path.read_text())

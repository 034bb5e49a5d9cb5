"""What a protocol designer asks first: per physical property, does it hold, when does it fail, what fixes it.

Computed from the verdict rows of a report and nothing else:

* ``witness``: the counterexample of a refuted row as one record (exact state, failing step, margin, whether
  the state is physically admissible, a sentence in words and numbers);
* ``findings``: one line per physical property (collision, min-gap, MPC feasibility, rule realisability,
  lane-change safety): verdict, the readings and assumptions it depends on, the smallest exact counterexample,
  the repair that a shipped variant's committed report shows to fix it (never one no engine checked);
* ``root_causes``: refutations grouped by the situation their counterexamples reduce to, computed from the
  counterexample data (the motion phase of follower and leader, the step where the margin fails; for a
  simulated run, the first violation of the run), each group with the obligations it refutes;
* ``coverage``: every numbered statement of the paper (``prove.statements.COVERAGE``) with its verdicts.

Which rows speak about which physical property is the table ``PROPERTY_OF`` (by row id or id prefix);
every other row is a step of the paper's argument ("proof step"). ``provesafe audit`` classifies its
changes with the same table.
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

from ..interpretations import AMBIGUITIES
from ..params import Params, fstr
from .properties import HELD, PROPERTIES, PROPERTY_OF, TITLES, kind_of, property_of  # noqa: F401
from .verdicts import Row

# -- counterexamples as one record --------------------------------------------------------------------

@dataclass
class Witness:
    """A refuted row's counterexample: exact state, failing step, margin, physical admissibility, words."""

    kind: str  # "state" (an exact point, one slot or none), "simulation" (a run), "symbolic" (no state)
    state: dict[str, Fraction]
    label: str
    margin: Fraction | None
    physical: bool | None
    slots: int
    words: str
    situation: tuple[str, ...]
    situation_text: str
    file: str = ""

    def size(self) -> tuple[int, int, int]:
        """The order 'smallest counterexample' uses: fewest slots, then the shortest numbers."""
        digits = sum(len(fstr(x)) for x in self.state.values())
        return ({"state": 0, "symbolic": 1, "simulation": 2}[self.kind], self.slots, digits)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "state": {k: fstr(x) for k, x in self.state.items()}, "step": self.label,
                "margin": None if self.margin is None else fstr(self.margin), "physical": self.physical,
                "slots": self.slots, "words": self.words, "situation": self.situation_text}


def num(x: Fraction) -> str:
    """An exact number with its decimal value when it is not a whole number: ``2499/1250 (1.9992)``."""
    if x.denominator == 1:
        return str(x.numerator)
    return f"{fstr(x)} ({float(x):.6g})"


def _frac(x: Any) -> Fraction | None:
    if x is None:
        return None
    try:
        return Fraction(str(x))
    except (ValueError, ZeroDivisionError):
        return None


def _k_of(label: str) -> int | None:
    m = re.search(r"k\s*=\s*(\d+)", label)
    return int(m.group(1)) if m else None


def _when(label: str) -> tuple[str, int]:
    """(when the margin fails, slots simulated) from a margin label."""
    k = _k_of(label)
    if k is not None:
        return ("in the first slot (k = 0)", 1) if k == 0 else ("later in the horizon (k >= 1)", k + 1)
    if label == "t+h":
        return "in the first slot (k = 0)", 1
    return "at the initial state", 0


def _phase(x: Fraction | None, params: Params) -> str:
    if x is None:
        return "-"
    step = -params.a_i * params.h
    if x == 0:
        return "at rest"
    if x <= step:
        return "stopping within one slot"
    if x <= params.horizon * step:
        return "stopping within the horizon"
    return "moving"


def _vmax(params: Params) -> Fraction:
    return max(params.iv.v_max, params.hv.v_max)


def _physical_state(state: dict[str, Fraction], params: Params) -> bool:
    speeds = [state[k] for k in ("v", "vL", "vF", "u", "w", "v2") if k in state]
    if any(s < 0 or s > _vmax(params) for s in speeds):
        return False
    return not ("gap" in state and state["gap"] <= 0)


def _label_words(label: str) -> str:
    k = _k_of(label)
    if k is not None:
        return f"MPC constraint at k = {k}"
    return {"t+h": "the initial condition one slot later (t+h)", "t": "the claim at the initial time",
            "margin": "the inequality"}.get(label, label)


def state_witness(cx: dict[str, Any], params: Params) -> Witness:
    """A witness from a prove / certify counterexample record (``state``, ``actions``, margin label and value)."""
    state: dict[str, Fraction] = {}
    for k, x in (cx.get("state") or {}).items():
        f = _frac(x)
        if f is not None:
            state[k] = f
    for k, x in (cx.get("actions") or {}).items():
        f = _frac(x)
        if f is not None:
            state[{"follower_first_move_u": "u", "first_move_u": "u", "leader_speed_w": "w",
                   "leader_w": "w"}.get(k, k)] = f
    label = str(cx.get("margin_label") or (cx.get("margin") if "value" in cx else "") or "")
    margin = _frac(cx.get("value") if "value" in cx else cx.get("margin"))
    if not state:
        text = f"{label}" + (f": {cx['replay'].get('dimension_problems')}" if isinstance(cx.get("replay"), dict)
                             and cx["replay"].get("dimension_problems") else "")
        return Witness("symbolic", {}, label, margin, None, 0, text or "a symbolic argument",
                       ("static", label), f"{label} (no state: a symbolic argument)")
    when, slots = _when(label)
    parts = []
    names = {"v": "follower speed v", "vL": "leader speed vL", "gap": "gap", "u": "follower's first move u",
             "w": "leader's speed over the slot w", "v2": "higher speed v2", "W": "lane width W_l"}
    units = {"gap": "m", "W": "m"}
    for k, x in state.items():
        parts.append(f"{names.get(k, k)} = {num(x)} {units.get(k, 'm/s')}")
    acts = cx.get("actions") or {}
    if "follower" in acts:
        parts.append("the follower brakes maximally")
    words = ", ".join(parts)
    if margin is not None:
        words += f": {_label_words(label)} is violated, margin {num(margin)} m"
    elif label:
        words += f": {label} is violated"
    if "v" in state or "vL" in state:
        fv, lv = _phase(state.get("v"), params), _phase(state.get("vL"), params)
        situation: tuple[str, ...] = ("state", fv, lv, when)
        bits = []
        if fv != "-":
            bits.append(f"follower {fv}")
        if lv != "-":
            bits.append(f"leader {lv}")
        if "v" in state and "vL" in state and state["vL"] > state["v"] and lv == "moving":
            bits.append("leader faster")
            situation = (*situation, "leader faster")
        text = ", ".join(bits) + f": the margin fails {when}"
    else:
        situation = ("static", label)
        text = f"{label} fails at the state shown"
    return Witness("state", state, label, margin, _physical_state(state, params), slots, words, situation, text)


def _lane_leader_accels(scenario: dict[str, Any]) -> str:
    out = []
    for lane, segs in sorted((scenario.get("leader") or {}).items()):
        segs_text = ", ".join(f"{_frac(s.get('accel'))} m/s^2 for {s.get('slots')} slots" for s in segs)
        out.append(f"front vehicle of lane {lane}: {segs_text}")
    return "; ".join(out)


def simulation_witness(doc: dict[str, Any], params: Params, file: str = "") -> Witness:
    """A witness from a counterexample file of the hunt (scenario, violation, exact replay's violations)."""
    sc = doc.get("scenario") or {}
    vehicles = sc.get("vehicles") or []
    viol = doc.get("violation") or {}
    step = int(viol.get("step") or 0)
    margin = _frac(viol.get("margin"))
    if margin is None and viol.get("margin_bounds"):
        margin = _frac(viol["margin_bounds"][1])
    lanes: dict[int, list[tuple[Fraction, int, dict[str, Any]]]] = {}
    physical = True
    for i, veh in enumerate(vehicles):
        x, sp_ = _frac(veh.get("x")) or Fraction(0), _frac(veh.get("v")) or Fraction(0)
        cls = str(veh.get("cls", "iv"))
        vmax = params.vehicle(cls).v_max if cls in ("iv", "hv") else _vmax(params)
        physical &= 0 <= sp_ <= vmax
        lanes.setdefault(int(veh.get("lane", 0)), []).append((x, i, veh))
    for row in lanes.values():
        xs = sorted(x for x, _, _ in row)
        physical &= all(b - a > 0 for a, b in itertools.pairwise(xs))
    desc = []
    for lane in sorted(lanes, reverse=True):
        vs = sorted(lanes[lane], key=lambda t: -t[0])
        items = []
        for x, i, veh in vs:
            tgt = f" -> lane {veh['target_lane']}" if veh.get("target_lane") is not None else ""
            speed = num(_frac(veh.get("v")) or Fraction(0))
            items.append(f"{str(veh.get('cls')).upper()} {i} at x = {num(x)} m, {speed} m/s{tgt}")
        desc.append(f"lane {lane}: " + ", ".join(items))
    events = list(((doc.get("replay") or {}).get("violations")) or [])
    first = min(events, key=lambda e: int(e.get("step") or 0)) if events else {**viol, "property": doc.get("property")}
    i0 = int(first.get("vehicle") or 0)
    cls0 = str(vehicles[i0].get("cls", "?")).upper() if 0 <= i0 < len(vehicles) else "?"
    detail0 = re.sub(r"[-\d./]+ m", "", str(first.get("detail") or "")).strip()
    step0 = int(first.get("step") or 0)
    when0 = "in the first slot" if step0 <= 1 else "later in the run"
    prop = str(doc.get("property") or "")
    words = (f"{len(vehicles)} vehicles ({'; '.join(desc)}); {_lane_leader_accels(sc)}. '{prop}' is violated at step "
             f"{step} (t = {float(step * params.h):.4g} s) by vehicle {viol.get('vehicle')}"
             + (f", margin {num(margin)} m" if margin is not None else "")
             + (f"; the run's first violation: '{first.get('property')}' by {cls0} {i0} at step {step0}"
                f"{f' ({detail0})' if detail0 else ''}" if events else ""))
    situation = ("simulation", str(first.get("property")), cls0, when0)
    text = (f"in simulation, the first violation of the run is '{first.get('property')}' by an {cls0} {when0}"
            + (f" ({detail0})" if detail0 else ""))
    return Witness("simulation", {}, f"step {step}", margin, physical, step + 1, words, situation, text, file)


def witness_of(row: Row, params: Params) -> Witness | None:
    """The witness of a refuted row (the physical one a stage searched for replaces a non-physical one)."""
    if row.verdict != "refuted":
        return None
    got = row.extra.get("witness")
    if isinstance(got, Witness):
        return got
    doc = row.extra.get("cx_doc")
    if isinstance(doc, dict) and doc:
        wit = simulation_witness(doc, params, row.evidence)
    else:
        res = row.extra.get("result")
        cx = row.extra.get("physical_cx") or getattr(res, "counterexample", None)
        if not isinstance(cx, dict):
            return None
        wit = state_witness(cx, params)
        if row.extra.get("physical_cx") is None and row.extra.get("physical") is False:
            wit.physical = False
    row.extra["witness"] = wit
    return wit


# -- findings per physical property --------------------------------------------------------------------

@dataclass
class Finding:
    """One line of the findings table."""

    prop: str
    verdict: str  # fails | holds | holds-if | not-refuted | non-physical | none
    verdict_text: str
    readings: str
    assumptions: str
    counterexample: str
    repair: str
    anchor: str = ""
    rows: list[Row] = field(default_factory=list)

    @property
    def conditions(self) -> str:
        """The readings and the assumptions in one cell."""
        return "; ".join(x for x in (self.readings, self.assumptions) if x)

    def to_dict(self) -> dict[str, Any]:
        return {"property": self.prop, "title": TITLES[self.prop], "verdict": self.verdict,
                "verdict_text": self.verdict_text, "readings": self.readings, "assumptions": self.assumptions,
                "counterexample": self.counterexample, "repair": self.repair, "anchor": self.anchor,
                "rows": sorted({f"{r.engine}:{r.id}" for r in self.rows})}


def anchor(row_id: str) -> str:
    """The HTML anchor of an obligation's first row (``#ob-...``)."""
    return "ob-" + re.sub(r"[^A-Za-z0-9_.-]", "-", row_id)


def _is_default(row: Row, extra: str) -> bool:
    if extra:
        return False
    return all(AMBIGUITIES[a].default == o for a, o in row.interpretation.items() if a in AMBIGUITIES)


def _reading_of(row: Row, extra: str) -> str:
    non_default = [f"{a}={o}" for a, o in sorted(row.interpretation.items())
                   if a in AMBIGUITIES and AMBIGUITIES[a].default != o]
    if extra:
        non_default.append(extra)
    return ", ".join(non_default) or "default"


def assumption_status(rows: list[Row]) -> dict[str, list[str]]:
    """Assumption id -> the rows of this report that refute it (empty: not refuted here)."""
    from ..prove.obligations import ASSUMPTIONS

    refuted = {r.id for r in rows if r.verdict == "refuted" and (r.extra.get("physical") is not False)}
    out: dict[str, list[str]] = {}
    for aid, a in ASSUMPTIONS.items():
        out[aid] = sorted(i for i in refuted if any(i == c or i.startswith(c + "/") for c in a.checked_by))
    return out


def _assumption_text(aids: list[str], status: dict[str, list[str]]) -> str:
    from ..prove.obligations import ASSUMPTIONS

    out = []
    for aid in aids:
        a = ASSUMPTIONS.get(aid)
        if a is None:
            continue
        ref = status.get(aid) or []
        out.append(f"assumes {a.text}" + (f" — REFUTED in this report ({', '.join(ref[:3])})" if ref else
                                          " (not refuted here)"))
    return "; ".join(out)


def findings(rows: list[Row], params: Params, repaired: list[dict[str, Any]] | None = None) -> list[Finding]:
    """The findings table (module docstring); *repaired*: the shipped repairs' ids, descriptions and verdicts,
    most complete first."""
    status = assumption_status(rows)
    out = []
    for prop in PROPERTIES:
        mine = [(r, property_of(r.id)) for r in rows if (property_of(r.id) or ("", ""))[0] == prop]
        prs = [r for r, _ in mine]
        extra = {id(r): (p or ("", ""))[1] for r, p in mine}
        if not prs:
            out.append(Finding(prop, "none", "no row checks it", "", "", "", ""))
            continue
        refuted = [r for r in prs if r.verdict == "refuted"]
        phys = [r for r in refuted if getattr(witness_of(r, params), "physical", None) is not False]
        aids = sorted({a for r in prs for a in r.assumptions})
        assumptions = _assumption_text(aids, status)
        best_row, best = None, None
        for r in phys:
            w = witness_of(r, params)
            if w is not None and (best is None or (not _is_default(r, extra[id(r)]), w.size())
                                  < (not _is_default(best_row, extra[id(best_row)]), best.size())):  # type: ignore[arg-type]
                best_row, best = r, w
        if phys:
            ids = sorted({r.id for r in phys})
            on_default = [r for r in phys if _is_default(r, extra[id(r)])]
            verdict = "fails"
            vtext = f"**FAILS**: refuted by {', '.join(f'`{i}`' for i in ids[:4])}" + (
                f" and {len(ids) - 4} more" if len(ids) > 4 else "")
            readings = ("fails on the default readings" if on_default else
                        "fails only on: " + "; ".join(sorted({_reading_of(r, extra[id(r)]) for r in phys})[:4]))
            held_readings = sorted({_reading_of(r, extra[id(r)]) for r in prs if r.verdict in HELD})
            if held_readings:
                readings += f"; proved/certified rows on {len(held_readings)} reading(s)"
            cx = ""
            if best is not None and best_row is not None:
                cx = (f"`{best_row.id}` [{_reading_of(best_row, extra[id(best_row)])}]: {best.words}")
        elif refuted:
            verdict, vtext = "non-physical", "refuted only at non-physical states (see the rows)"
            readings, cx = "", ""
        else:
            held = [r for r in prs if r.verdict in HELD]
            unknown = [r for r in prs if r.verdict == "unknown"]
            refuted_assumptions = any(status.get(a) for a in aids)
            readings = "every reading checked"
            cx = ""
            if held and refuted_assumptions:
                verdict = "holds-if"
                vtext = "**holds only under an assumption this report refutes** (not unconditional safety)"
            elif held and not unknown:
                verdict, vtext = "holds", "holds (proved/certified on every reading checked)"
            elif held:
                verdict, vtext = "holds-if", (f"proved where decided; {len(unknown)} row(s) undecided or not "
                                              "searched to a proof")
            else:
                verdict = "not-refuted"
                vtext = "no counterexample found (a bounded search, not a proof)"
        repair = _repair_text(prop, prs, repaired)
        first = min(prs, key=lambda r: (r.verdict != "refuted", r.id)).id
        out.append(Finding(prop, verdict, vtext, readings, assumptions, cx, repair, anchor(first), prs))
    return out


def _repair_text(prop: str, prs: list[Row], repaired: list[dict[str, Any]] | None) -> str:
    """Which shipped repair's committed report decides the refuted rows of *prop*: the first (most complete)
    repair that proves or clears any of them, with the ones it leaves; else "none known" naming what stays
    refuted in each."""
    refuted_ids = sorted({r.id for r in prs if r.verdict == "refuted"})
    if not repaired or not refuted_ids:
        return ""
    nones = []
    for doc in repaired:
        there: dict[str, set[str]] = {}
        for r in doc.get("verdicts", []):
            there.setdefault(r["id"], set()).add(r["verdict"])
        fixed = [i for i in refuted_ids if there.get(i) and "refuted" not in there[i] and there[i] <= {*HELD}]
        searched = [i for i in refuted_ids if there.get(i) and "refuted" not in there[i] and i not in fixed]
        still = [i for i in refuted_ids if "refuted" in there.get(i, set())]
        name = doc.get("id", "")
        if not fixed and not searched:
            if still:
                nones.append(f"`{name}` does not fix it (still refuted there: {', '.join(still[:3])})")
            continue
        text = f"`{name}` ({doc.get('description', '')}): its committed report proves " + (
            ", ".join(f"`{i}`" for i in fixed) or "none")
        if searched:
            text += "; no counterexample found there for " + ", ".join(f"`{i}`" for i in searched)
        if still:
            text += "; still refuted there: " + ", ".join(f"`{i}`" for i in still)
        return text
    return f"none known: {'; '.join(nones)}" if nones else ""


# -- root causes ------------------------------------------------------------------------------------------

@dataclass
class RootCause:
    """Refutations whose counterexamples reduce to one situation."""

    situation: str
    key: tuple[str, ...]
    members: list[tuple[Row, Witness]]
    physical: bool

    @property
    def obligations(self) -> list[str]:
        return sorted({r.id for r, _ in self.members})

    def summary(self, params: Params) -> str:
        margins = sorted({_scaled(w.margin, params) for _, w in self.members
                          if w.margin is not None and w.kind == "state"})
        ex = min(self.members, key=lambda rw: rw[1].size())
        text = f"Margins: {', '.join(margins[:5])}{' ...' if len(margins) > 5 else ''}. " if margins else ""
        return text + f"Smallest: `{ex[0].id}`: {ex[1].words}"

    def to_dict(self, params: Params) -> dict[str, Any]:
        counts: dict[str, int] = {}
        for r, _ in self.members:
            counts[r.id] = counts.get(r.id, 0) + 1
        return {"situation": self.situation, "physical": self.physical, "summary": self.summary(params),
                "obligations": [{"id": i, "readings": n, "anchor": anchor(i)} for i, n in sorted(counts.items())]}


def _scaled(m: Fraction, params: Params) -> str:
    """A margin as a simple multiple of |a| h^2 (a = a^i_min or a^h_min) when there is one, else exact."""
    best = None
    for name, a in (("a^i_min", params.a_i), ("a^h_min", params.a_h)):  # a^i_min first: the common unit
        c = m / (-a * params.h ** 2)
        if c.denominator <= 8 and abs(c.numerator) <= 64:
            best = (c, name)
            break
    if best is None:
        return f"{fstr(m)} m"
    return f"{fstr(best[0])} |{best[1]}| h^2"


def root_causes(rows: list[Row], params: Params) -> list[RootCause]:
    """Refuted rows grouped by the situation of their witnesses (module docstring), largest group first."""
    groups: dict[tuple[str, ...], RootCause] = {}
    for r in rows:
        w = witness_of(r, params)
        if w is None:
            continue
        phys = w.physical is not False
        key = (*w.situation, "physical" if phys else "non-physical")
        text = w.situation_text if phys else f"only non-physical states (gap <= 0 or speeds out of range): " \
            f"{w.situation_text}"
        grp = groups.setdefault(key, RootCause(text, key, [], phys))
        grp.members.append((r, w))
    return sorted(groups.values(), key=lambda g: (not g.physical, -len(g.obligations), g.situation))


# -- coverage of the paper ----------------------------------------------------------------------------------

@dataclass
class CoverageLine:
    ref: str
    text: str
    obligations: list[tuple[str, str]]  # (id, verdict summary)
    reason: str


def coverage(rows: list[Row]) -> list[CoverageLine]:
    from ..prove.statements import COVERAGE

    out = []
    for st in COVERAGE:
        items = []
        for oid in st.obligations:
            mine = [r for r in rows if r.id == oid or r.id.startswith(oid + "/")]
            if not mine:
                items.append((oid, "not run in this report"))
                continue
            counts: dict[str, int] = {}
            for r in mine:
                counts[r.verdict] = counts.get(r.verdict, 0) + 1
            items.append((oid, ", ".join(f"{n} {k}" for k, n in sorted(counts.items()))))
        out.append(CoverageLine(st.ref, st.text, items, st.reason))
    return out


# -- everything at once ------------------------------------------------------------------------------------

@dataclass
class Analysis:
    """Findings, root causes and coverage of one report."""

    findings: list[Finding]
    root_causes: list[RootCause]
    coverage: list[CoverageLine]
    params: Params

    def to_json(self) -> dict[str, Any]:
        return {"headline": headline(self.findings), "findings": [f.to_dict() for f in self.findings],
                "root_causes": [g.to_dict(self.params) for g in self.root_causes],
                "coverage": [{"statement": c.ref, "text": c.text,
                              "obligations": [{"id": i, "verdicts": v} for i, v in c.obligations],
                              "not_formalised": c.reason} for c in self.coverage]}


def analyse(rows: list[Row], params: Params, repaired: list[dict[str, Any]] | None = None) -> Analysis:
    """Witnesses (cached on the rows), findings, root causes and coverage."""
    for r in rows:
        witness_of(r, params)
    return Analysis(findings(rows, params, repaired), root_causes(rows, params), coverage(rows), params)


def headline(found: list[Finding]) -> str:
    """The answer to "can two vehicles collide, and when" in one sentence, from the collision finding."""
    f = next((x for x in found if x.prop == "collision"), None)
    if f is None or f.verdict == "none":
        return "Collision: no row of this report checks it."
    if f.verdict == "fails":
        return f"Can two vehicles collide? **Yes** ({f.readings.split(';')[0]}): {f.counterexample}"
    if f.verdict == "holds-if":
        return ("Can two vehicles collide? Proved impossible only under assumptions: "
                f"{f.assumptions or 'some rows are undecided'}.")
    if f.verdict == "holds":
        return "Can two vehicles collide? No: every collision row is proved or certified on every reading checked."
    return f"Can two vehicles collide? {f.verdict_text}."


def readme_lines(doc: dict[str, Any]) -> list[str]:
    """The findings table of a ``verdicts.json`` as Markdown lines (the README's summary block)."""
    out = [str(doc.get("headline", "")), "",
           "| property | verdict | readings, assumptions | smallest exact counterexample | known repair |",
           "|---|---|---|---|---|"]
    for f in doc.get("findings", []):
        cells = [f["title"], f["verdict_text"], "; ".join(x for x in (f["readings"], f["assumptions"]) if x),
                 f["counterexample"], f["repair"]]
        out.append("| " + " | ".join(c.replace("|", "\\|") or "-" for c in cells) + " |")
    return out

"""Issue 15: a report that tells a protocol designer the truth at a glance (one test group per item)."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import pytest

from provesafe.catalog import get_protocol
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.prove import run_prove
from provesafe.prove.obligations import ASSUMPTIONS, SPECS
from provesafe.prove.statements import COVERAGE
from provesafe.report.audit import audit
from provesafe.report.build import build_report
from provesafe.report.findings import PROPERTIES, analyse, root_causes, state_witness
from provesafe.report.settings import Settings
from provesafe.report.verdicts import Row
from provesafe.verdict import ObligationResult, Verdict

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "tests" / "fixtures" / "variants"
COMMITTED = (ROOT / "reports" / "lmk-paper", ROOT / "reports" / "lmk-repaired-paper")
PARAMS = load_params("paper")
SMALL = ("thm1.no-collision", "thm1.braking-feasible", "d0.floor", "lemma2.fig5-applicable")


@pytest.fixture(scope="module")
def small_report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("findings") / "r"
    build_report(get_protocol("lmk"), PARAMS, out_dir=out, interpretation=Interpretation(),
                 settings=Settings(stages=("prove",), workers=1, obligations=SMALL))
    return out


def _row(oid: str, state: dict[str, str], label: str, margin: str, verdict: str = "refuted",
         engine: str = "prove") -> Row:
    res = ObligationResult(oid, "claim", {}, Verdict(verdict), "reason", {},
                           {"state": state, "margin_label": label, "margin": margin}, engine=engine)
    return Row(engine, oid, "claim", {}, verdict, "reason", "", {"result": res})


# -- 1. findings first ---------------------------------------------------------------------------------------

def test_report_opens_with_the_findings_table(small_report: Path) -> None:
    """The first section after the title is the findings table, one line per physical property."""
    md = (small_report / "report.md").read_text()
    sections = [line for line in md.splitlines() if line.startswith("## ")]
    assert "## Findings" == sections[0]
    table = md.split("## Findings", 1)[1].split("\n## ", 1)[0]
    for title in ("Collision", "Minimal gap", "MPC feasibility", "HV rule realisable", "Lane-change safety"):
        assert f"| {title}" in table or f"| [{title}" in table


def test_a_holds_resting_on_a_refuted_assumption_says_so(small_report: Path) -> None:
    """thm1.no-collision is proved but assumes MPC (5) feasible, which thm1.braking-feasible refutes: the collision
    finding is not unconditional safety, and the statement summary says so too."""
    doc = json.loads((small_report / "verdicts.json").read_text())
    collision = next(f for f in doc["findings"] if f["property"] == "collision")
    assert "holds-if" == collision["verdict"]
    assert "REFUTED in this report" in collision["assumptions"]
    rows = [r for r in doc["verdicts"] if r["id"] == "thm1.no-collision"]
    assert rows and all(["mpc5-feasible"] == r["assumptions"] for r in rows)
    thm1 = next(line for line in doc["summary"] if line.startswith("Theorem 1"))
    assert "only if MPC (5)" in thm1 and "thm1.braking-feasible" in thm1


def test_assumptions_are_declared_with_their_obligations() -> None:
    """Every assumption an obligation names is registered, and is decided by some obligation or report row."""
    for spec in SPECS.values():
        for aid in spec.assumptions:
            assert aid in ASSUMPTIONS, (spec.id, aid)
    for a in ASSUMPTIONS.values():
        assert a.checked_by
        assert any(c in SPECS for c in a.checked_by)


@pytest.mark.parametrize("folder", COMMITTED, ids=lambda p: p.name)
def test_committed_reports_open_with_the_findings(folder: Path) -> None:
    """The committed reports answer 'can two vehicles collide' in the first screen."""
    md = (folder / "report.md").read_text().splitlines()
    first_screen = "\n".join(md[:20])
    assert "## Findings" in first_screen
    assert "Can two vehicles collide?" in first_screen
    assert "[Collision" in first_screen


# -- 2. root causes -------------------------------------------------------------------------------------------

def test_root_causes_are_grouped_from_the_counterexample_data() -> None:
    """Counterexamples in the same situation (follower at rest, leader stopping within the slot, first slot) form one
    group whatever their obligation; the same obligation in another situation goes elsewhere."""
    step = "2/25"  # |a_i| h: the leader stops within the slot
    rows = [_row("a.one", {"v": "0", "vL": step, "gap": "2499/1250"}, "k=0", "-3/2500"),
            _row("b.two", {"v": "0", "vL": step, "gap": "59969/30000"}, "t+h", "-1/750"),
            _row("c.three", {"v": "0", "vL": "3/50", "gap": "79983/40000"}, "t+h", "-33/40000"),
            _row("a.one", {"v": "0", "vL": "42"}, "margin", "-11067/100"),
            _row("d.held", {}, "", "", verdict="proved")]
    groups = root_causes(rows, PARAMS)
    assert 2 == len(groups)
    assert ["a.one", "b.two", "c.three"] == groups[0].obligations
    assert "follower at rest" in groups[0].situation and "first slot" in groups[0].situation
    assert ["a.one"] == groups[1].obligations and "leader faster" in groups[1].situation
    assert "3/2 |a^i_min| h^2" in groups[0].summary(PARAMS)


def test_multi_lane_hunt_rows_name_their_readings() -> None:
    """A hunt row lists the reading of every ambiguity its world's simulator reads, never 'all ambiguities'."""
    from provesafe.report.stages import world_readings

    ml = world_readings(Interpretation(), multi_lane=True)
    sl = world_readings(Interpretation(), multi_lane=False)
    assert {"cstar", "multi.iv-hv-behind", "lane.a", "infeasible", "safe"} <= set(ml)
    assert "cstar" not in sl and "infeasible" in sl
    assert "literal" == ml["multi.iv-hv-behind"]


# -- 3. physical counterexamples ------------------------------------------------------------------------------

def test_a_negative_gap_is_not_physical() -> None:
    """A counterexample at gap <= 0 is marked non-physical; one at gap > 0 and speeds in range is physical."""
    assert state_witness({"state": {"v": "0", "vL": "42", "gap": "-363547/2500"}, "margin_label": "t+h",
                          "margin": "-1"}, PARAMS).physical is False
    assert state_witness({"state": {"v": "0", "vL": "2/25", "gap": "2499/1250"}, "margin_label": "k=0",
                          "margin": "-3/2500"}, PARAMS).physical is True


def test_certify_counterexample_at_negative_gap_is_replaced_by_a_physical_one() -> None:
    """certify's recursive-feasibility cell at a negative gap: the report re-decides the claim with gap > 0 exactly
    and keeps a physical counterexample that replays exactly on the claim."""
    from provesafe.certify.margins import build_problem
    from provesafe.compile import exact_function
    from provesafe.report.stages import physical_search

    rk = "single.iv.follower-hv"
    reading = {"d0.sign": "raw", "ds.dmin": "quoted", "lead.accel": "rule", "lead.clip": "clip",
               "lead.index": "recursive"}
    res = ObligationResult(f"recursive-feasibility/{rk}/a_i-leader", "c", reading, Verdict.REFUTED, "r",
                           {"rule_key": rk, "leader": "a_i", "counterexamples": []},
                           {"state": {"v": "7", "vL": "42", "u": "176/25", "w": "1048/25", "gap": "-1569901/15000"},
                            "margin": "t+h", "value": "-1053/10000"}, engine="certify")
    row = Row("certify", f"recursive-feasibility/{rk}/a_i-leader", "c", reading, "refuted", "r", "", {"result": res})
    physical_search(get_protocol("lmk"), PARAMS, row)
    cx = row.extra["physical_cx"]
    point = {k: Fraction(x) for k, x in cx["state"].items()}
    assert point["gap"] > 0
    claim = build_problem(get_protocol("lmk"), PARAMS, "recursive-feasibility", rk, Interpretation(reading),
                          "a_i").replay
    names = [str(s) for s in claim.variables]
    args = [point[n] for n in names]
    assert all(exact_function(b.expr, names)(*args) >= 0 for b in claim.constraints)
    assert exact_function(claim.margins[cx["margin"]], names)(*args) < 0
    assert "physical counterexample" in row.reason


# -- 4. coverage --------------------------------------------------------------------------------------------------

def test_every_obligation_maps_to_a_numbered_statement() -> None:
    """Every obligation is named by some statement of COVERAGE; every statement has obligations or a reason."""
    named = {o for st in COVERAGE for o in st.obligations}
    assert set(SPECS) <= named
    for st in COVERAGE:
        assert st.obligations or st.reason, st.ref
    refs = " ".join(st.ref for st in COVERAGE)
    for ref in ("Theorem 1", "Theorem 2", "Theorem 3", "Theorem 4", "Lemma 1", "Lemma 2", "eq. (5)", "eq. (6)",
                "eq. (8)", "eq. (15)", "Fig. 4", "Fig. 5"):
        assert ref in refs


@pytest.mark.parametrize(("oid", "reading", "verdict"), [
    ("d0.equal-speeds", {}, "proved"),
    ("platoon.spacing-floor-unequal", {"d0.sign": "raw"}, "refuted"),
    ("platoon.spacing-floor-unequal", {"d0.sign": "floor"}, "proved"),
    ("ds.exceeds-stopping-distance", {"ds.dmin": "quoted"}, "proved"),
    ("lemma2.rho-equivalence", {"lane.a": "iv", "ds.dmin": "quoted"}, "proved"),
    ("lemma2.monotone", {"lane.a": "iv", "ds.dmin": "quoted", "lemma2.cos": "literal"}, "refuted"),
    ("lemma2.monotone", {"lane.a": "iv", "ds.dmin": "quoted", "lemma2.cos": "arc"}, "proved"),
    ("lemma2.fig5-applicable", {"lane.a": "iv", "ds.dmin": "quoted", "lemma2.cos": "arc"}, "refuted"),
    ("lemma2.condition", {"lane.a": "iv", "lemma2.cos": "literal", "lemma2.sign": "magnitude"}, "refuted"),
])
def test_statement_known_answers(oid: str, reading: dict[str, str], verdict: str) -> None:
    """The statements the issue lists have rows with known answers (a unit error refutes Lemma 2's claim)."""
    res = run_prove(get_protocol("lmk"), PARAMS, obligations=[oid], interpretation=Interpretation(reading))
    (r,) = res.results
    assert reading == r.interpretation
    assert verdict == r.verdict.value, r.reason
    if verdict == "refuted":
        assert r.counterexample is not None


def test_safe_length_reading_is_refuted_at_the_initial_state() -> None:
    """Under safe=length, Theorem 1's initial condition already lets 4.5 m cars overlap (gap < L)."""
    res = run_prove(get_protocol("lmk"), PARAMS, obligations=["thm1.no-collision-length"],
                    interpretation=Interpretation())
    (r,) = res.results
    assert "refuted" == r.verdict.value
    assert Fraction(r.counterexample["state"]["gap"]) < PARAMS.vehicle_length


# -- 5. audit by consequence --------------------------------------------------------------------------------------

AUDIT = Settings(stages=("prove",), workers=1, obligations=("thm3.ds-dominates-d0", "thm1.min-gap"))
READING = Interpretation({"ds.dmin": "with-dmin"})  # d_s with d_min: lmk-repaired proves d_s >= D0_s


def test_audit_of_a_conservative_variant_exits_0_and_names_proof_steps(tmp_path: Path) -> None:
    """lmk-repaired with larger distances: d_s >= D0_s (a proof step) no longer holds, no physical property got
    worse, so the audit exits 0 and says the change is a proof step."""
    res = audit(get_protocol(str(FIXTURES / "repaired-conservative-plus1.toml")), get_protocol("lmk-repaired"),
                PARAMS, out_dir=tmp_path / "a", settings=AUDIT, interpretation=READING)
    assert 0 == res.exit_code
    assert any(c.id == "thm3.ds-dominates-d0" and c.kind == "proof step" for c in res.changes)
    text = (tmp_path / "a" / "audit.md").read_text()
    assert "No safety regression" in text and "proof step" in text


def test_audit_of_a_weakened_distance_exits_1_and_names_the_regression(tmp_path: Path) -> None:
    """lmk-repaired with D0_s keeping only d_min/2: min-gap held and now fails: a safety regression, exit 1."""
    res = audit(get_protocol(str(FIXTURES / "repaired-weak-d0.toml")), get_protocol("lmk-repaired"), PARAMS,
                out_dir=tmp_path / "a", settings=AUDIT, interpretation=READING)
    assert 1 == res.exit_code
    assert {"thm1.min-gap"} == {c.id for c in res.regressions}
    doc = json.loads((tmp_path / "a" / "audit.json").read_text())
    assert doc["safety_regressions"] and doc["changes_by_kind"]["safety regression"] >= 1
    assert "SAFETY REGRESSION" in (tmp_path / "a" / "audit.md").read_text()


# -- 6. the HTML page ----------------------------------------------------------------------------------------------

def _check_html(folder: Path) -> tuple[set[str], list[str]]:
    html5lib = pytest.importorskip("html5lib")
    parser = html5lib.HTMLParser(strict=True, namespaceHTMLElements=False)
    tree = parser.parse((folder / "index.html").read_text(encoding="utf-8"))
    ids = {el.get("id") for el in tree.iter() if el.get("id")}
    hrefs = [el.get("href") for el in tree.iter("a") if el.get("href")]
    for href in hrefs:
        if href.startswith("#"):
            assert href[1:] in ids, f"dangling internal link {href}"
        elif "://" not in href:
            assert (folder / href).exists(), f"missing file {href}"
    for img in tree.iter("img"):
        assert img.get("alt"), "a figure without alt text"
    return ids, hrefs


def test_html_page_carries_findings_and_resolves_every_link(small_report: Path) -> None:
    """index.html parses as HTML5 (strict), has the findings table and the root causes, an anchor per obligation,
    and every internal link resolves."""
    ids, hrefs = _check_html(small_report)
    assert {"findings", "root-causes", "coverage", "verdicts"} <= ids
    for oid in SMALL:
        assert f"ob-{oid}" in ids
    assert any(h.startswith("#ob-") for h in hrefs)


@pytest.mark.parametrize("folder", COMMITTED, ids=lambda p: p.name)
def test_committed_html_pages_resolve_every_link(folder: Path) -> None:
    """The committed pages parse as HTML5 and every internal link resolves."""
    _check_html(folder)


def test_findings_cover_every_property(small_report: Path) -> None:
    """verdicts.json carries one finding per physical property, root causes and the coverage list."""
    doc = json.loads((small_report / "verdicts.json").read_text())
    assert list(PROPERTIES) == [f["property"] for f in doc["findings"]]
    assert doc["root_causes"] and doc["coverage"]
    assert doc["headline"].startswith("Can two vehicles collide?")


def test_analysis_of_no_rows_says_nothing_is_checked() -> None:
    """Without rows, every property says no row checks it (never 'holds')."""
    a = analyse([], PARAMS)
    assert all("none" == f.verdict for f in a.findings)

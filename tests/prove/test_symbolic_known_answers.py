"""Known answers of `provesafe prove --symbolic`: one per outcome kind, and the certificate checker itself."""

from __future__ import annotations

import json
from fractions import Fraction

import pytest
import sympy as sp

from provesafe.catalog import get_protocol
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.prove.obligations import SPECS
from provesafe.prove.parametric import certificate as cert
from provesafe.prove.parametric.decision import Settings
from provesafe.prove.parametric.polys import Cond
from provesafe.prove.parametric.run import reference, run_obligation
from provesafe.vocabulary import SYM

LMK = get_protocol("lmk")
ST = Settings(include=(reference(1),))


def _run(oid: str, **choices: str):
    return run_obligation(SPECS[oid], LMK, Interpretation(dict(choices)), ST)


def _certificates(x):
    if isinstance(x, dict):
        if {"target", "terms", "conditions"} <= set(x):
            yield x
        for v in x.values():
            yield from _certificates(v)
    elif isinstance(x, list):
        for v in x:
            yield from _certificates(v)


def _recheck_all(evidence) -> int:
    """Every certificate of the evidence, read back from its JSON and re-expanded: all hold."""
    n = 0
    for c in _certificates(json.loads(json.dumps(evidence, default=str))):
        assert cert.from_dict(c).holds(), c
        n += 1
    return n


def test_proved_for_all_parameters():
    """The remark after eq. (6) read as a floor holds for every parameter set, with a re-checkable certificate."""
    r = _run("d0.floor", **{"d0.sign": "floor"})
    assert "proved" == r.evidence["outcome"]
    assert "proved" == r.verdict.value
    assert _recheck_all(r.evidence) >= 1


def test_proved_for_every_horizon():
    """The recursive leader prediction is sound for every horizon N (telescoping lemma) and every parameter set."""
    r = _run("mpc.prediction-sound")
    assert "proved" == r.evidence["outcome"]
    (reg,) = r.evidence["regions"]
    (part,) = reg["parts"].values()
    assert part["horizon_lemma"]["proved"]
    assert _recheck_all(r.evidence) >= 1


def test_family_refutes_for_all_parameters():
    """D0_s as printed falls below d_min - a h^2/2 for every parameter set: at v = 0, vL = v_max."""
    r = _run("d0.floor")
    assert "family" == r.evidence["outcome"]
    (reg,) = r.evidence["regions"]
    assert reg["cell"]["text"] == "every admissible parameter set"
    fam = next(iter(reg["parts"].values()))["family"]
    assert {"v": "0", "vL": "v_max"} == fam["state"]
    assert not fam["conditions_open"]
    assert len(fam["replays"]) >= 3 and all(x["violated"] for x in fam["replays"])
    assert _recheck_all(r.evidence) >= 1


def test_exact_condition():
    """d_s(v, a_h) >= D0_s(v, vL, a_h) (proof of Theorem 3, d_s as quoted) holds exactly when d_min = 0."""
    r = _run("thm3.ds-dominates-d0")
    assert "condition" == r.evidence["outcome"]
    cells = {(reg["cell"]["d_min_zero"], tuple(reg["cell"]["conditions"])): reg["status"]
             for reg in r.evidence["regions"]}
    assert {(True, ()): "proved", (False, ("d_min > 0",)): "refuted"} == cells
    assert "holds exactly when (d_min = 0)" in r.reason
    _recheck_all(r.evidence)


@pytest.mark.slow
def test_families_split_at_a_parameter_condition():
    """Theorem 1's induction step fails for every parameter set, by two families: the stopped follower behind a
    leader that can still brake (v_max >= |a_i| h), and one behind a leader at v_max (v_max < |a_i| h)."""
    r = _run("thm1.invariance")
    assert "family" == r.evidence["outcome"]
    states = sorted(next(iter(reg["parts"].values()))["family"]["state"]["vL"] for reg in r.evidence["regions"]
                    if reg["status"] == "refuted")
    assert ["-a_i*h", "v_max"] == states


def test_certificate_checker_rejects_a_wrong_identity():
    """A certificate whose identity does not expand to zero, or with a negative coefficient, is rejected."""
    v, v_max, h, a_i = SYM["v"], SYM["v_max"], SYM["h"], SYM["a_i"]
    conds = [Cond(v, False, "v >= 0"), Cond(v_max - v, False, "v <= v_max"), Cond(h, True, "h > 0"),
             Cond(-a_i, True, "a_i < 0")]
    good = cert.find(v_max + (-a_i) * h, conds, strict=True)
    assert good is not None and good.holds()
    bad = cert.Certificate(good.target + 1, good.conds, good.terms, True)
    assert not bad.holds()
    neg = cert.Certificate(v - v_max, conds, [cert.Term(Fraction(-1), ((1, 1),))], False)
    assert not neg.holds()
    assert cert.find(v - v_max, conds) is None  # false on the set: no certificate exists


def test_no_certificate_for_a_false_claim():
    """The search finds nothing for a polynomial that is negative somewhere on the set (here at v = 0)."""
    v, v_max, d_min = SYM["v"], SYM["v_max"], SYM["d_min"]
    conds = [Cond(v, False, "v >= 0"), Cond(v_max - v, False, "v <= v_max"), Cond(d_min, False, "d_min >= 0")]
    assert cert.find(v - d_min, conds) is None


@pytest.mark.parametrize("reading", [{}, {"d0.sign": "floor"}])
def test_paper_parameters_agree_with_the_per_set_verdict(reading):
    """Instantiated at the paper's parameters, the symbolic verdict of d0.floor is the per-set verdict."""
    from provesafe.prove import run_prove
    per_set = run_prove(LMK, load_params("paper"), Interpretation(reading), obligations=["d0.floor"]).results[0]
    sym = _run("d0.floor", **reading)
    expected = {"family": "refuted", "proved": "proved"}[sym.evidence["outcome"]]
    assert expected == per_set.verdict.value


def test_state_is_exact_at_sampled_parameters():
    """A family's state is an exact rational at every sampled parameter set it is replayed at."""
    r = _run("d0.floor")
    fam = next(iter(r.evidence["regions"][0]["parts"].values()))["family"]
    for rep in fam["replays"]:
        assert Fraction(rep["point"]["vL"]) == Fraction(rep["params"]["v_max"])


@pytest.mark.parametrize("target", [sp.Rational(9, 2), sp.Rational(1, 3), sp.Integer(7), sp.Integer(0)])
def test_a_constant_target_gets_a_certificate_that_holds(target):
    """Regression: a constant rational target was certified with the cleared constant as its term (9/2 -> 9) but
    the uncleared target, a certificate that fails its own re-check (committed proofs/lmk/symbolic/
    thm1.no-collision-length.json had '9/2 = 9'). The certificate's target is the cleared polynomial, as for every
    other target; it holds, also after the JSON round trip, and a negative constant gets none."""
    c = cert.find(target, [], strict=target != 0)
    assert c is not None and c.holds()
    assert cert.from_dict(json.loads(json.dumps(c.to_dict()))).holds()
    assert cert.find(-target - 1, [], strict=False) is None

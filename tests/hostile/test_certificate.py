"""`certify --check` cannot be fooled: every tampering a hostile user thinks of is INVALID (or a malformed file).

Each tampered certificate is made consistent the way an attacker would make it (counts, volume fractions and
verdict restated from the tampered cells), so the only thing left to catch is the tampering itself.
"""

from __future__ import annotations

import copy
import json
from fractions import Fraction
from typing import Any

import pytest

from provesafe.certify.certificate import check, load
from provesafe.errors import InvalidCertificate
from provesafe.params import fstr

from .conftest import cli, snapshot, tiny_certificate

SCOPE = {"claims": ["prediction-sound", "braking-feasible"], "rule_keys": ["single.hv"]}
ARGS = ("--claim", "prediction-sound", "--claim", "braking-feasible", "--rule", "single.hv")


def _restate(entry: dict[str, Any]) -> None:
    """Recompute counts, volume fractions and verdict of a problem entry from its cells (as an attacker would)."""
    counts = {s: 0 for s in ("certified", "refuted", "unknown", "vacuous")}
    vol = {s: Fraction(0) for s in counts}
    for c in entry["cells"]:
        counts[c["status"]] += 1
        v = Fraction(1)
        for lo, hi in c["bounds"]:
            v *= Fraction(hi) - Fraction(lo)
        vol[c["status"]] += v
    total = sum(vol.values()) or Fraction(1)
    entry["summary"] = {"counts": counts, "volume_fraction": {k: fstr(x / total) for k, x in vol.items()}}
    if counts["refuted"]:
        entry["verdict"] = "refuted"
    elif counts["unknown"] == 0:
        entry["verdict"] = "certified"
    else:
        entry["verdict"] = "unknown"


def _refuted_problem(cert: dict[str, Any]) -> dict[str, Any]:
    return next(p for p in cert["problems"] if p["verdict"] == "refuted")


def _invalid(cert: dict[str, Any], *words: str, **scope: Any) -> list[str]:
    res = check(cert, **(scope or SCOPE))
    assert not res.valid
    text = " ".join(res.failures)
    for w in words:
        assert w in text, res.failures
    return res.failures


def test_genuine_certificate_is_valid(small_cert):
    """The engine's own certificate passes, and the check states the verdicts it re-derived."""
    res = check(copy.deepcopy(small_cert), **SCOPE)
    assert [] == res.failures
    assert {"refuted", "certified"} == set(res.verdicts.values())
    assert res.refuted_replayed > 0 and res.certified_checked > 0


def test_box_shrunk_to_one_certified_cell_is_invalid(small_cert):
    """A problem whose box was shrunk to one certified cell (refuted region cut away) is INVALID."""
    cert = copy.deepcopy(small_cert)
    entry = _refuted_problem(cert)
    keep = next(c for c in entry["cells"] if c["status"] == "certified")
    entry["box"] = keep["bounds"]
    entry["edges"] = [[lo, hi] for lo, hi in keep["bounds"]]
    entry["cells"] = [dict(keep, root=[0] * len(keep["root"]), splits=[])]
    _restate(entry)
    assert "certified" == entry["verdict"]
    _invalid(cert, "is not the problem's box")


def test_box_moved_outside_the_domain_is_invalid(small_cert):
    """Shifting a problem's box (and every cell with it) beyond v_max is INVALID."""
    cert = copy.deepcopy(small_cert)
    entry = cert["problems"][1]
    shift = Fraction(100)

    def sh(x: str) -> str:
        return fstr(Fraction(x) + shift)

    entry["box"] = [[sh(a), sh(b)] for a, b in entry["box"]]
    entry["edges"] = [[sh(x) for x in e] for e in entry["edges"]]
    for c in entry["cells"]:
        c["bounds"] = [[sh(a), sh(b)] for a, b in c["bounds"]]
        c["splits"] = [[d, sh(t), s] for d, t, s in c["splits"]]
    _invalid(cert, "is not the problem's box")


def test_certificate_kept_after_v_max_changed_is_invalid(small_cert):
    """Raising v_max in the certificate's params without recomputing is INVALID (the box is rebuilt from it)."""
    cert = copy.deepcopy(small_cert)
    cert["params"]["hv"]["v_max"] = "60"
    _invalid(cert, "is not the problem's box")
    cert = copy.deepcopy(small_cert)
    cert["params"]["hv"]["v_max"] = "30"  # a smaller domain: the old cells no longer tile it
    _invalid(cert)


def test_refuted_cell_relabelled_vacuous_is_invalid(small_cert):
    """`vacuous` is checked: a refuted cell claimed to hold no admissible state is INVALID."""
    cert = copy.deepcopy(small_cert)
    entry = _refuted_problem(cert)
    for c in entry["cells"]:
        if c["status"] == "refuted":
            c["status"], c["point"], c["margin"] = "vacuous", None, None
    _restate(entry)
    assert "certified" == entry["verdict"]
    _invalid(cert, "vacuous, but no constraint")


def test_genuine_vacuous_cells_are_checked_and_valid():
    """Cells outside the admissible set (a library box override beyond v_max) are shown empty exactly."""
    box = {"vL": (Fraction(0), Fraction(100))}
    cert = tiny_certificate(box=box)
    res = check(cert, box=box, **SCOPE)
    assert [] == res.failures
    assert res.vacuous_checked > 0
    # the same certificate is not a certificate of the whole domain
    assert not check(cert, **SCOPE).valid


def test_refuted_cells_relabelled_unknown_are_invalid(small_cert):
    """Refuted cells downgraded to unknown (points kept, or removed) do not pass."""
    cert = copy.deepcopy(small_cert)
    entry = _refuted_problem(cert)
    for c in entry["cells"]:
        if c["status"] == "refuted":
            c["status"] = "unknown"
    _restate(entry)
    _invalid(cert, "stated unknown, but its recorded point is an exact counterexample")
    for c in entry["cells"]:
        c["point"] = c["margin"] = None
    _invalid(cert, "stated unknown, but the exact replay at")


def test_refuted_cell_relabelled_certified_is_invalid(small_cert):
    cert = copy.deepcopy(small_cert)
    entry = _refuted_problem(cert)
    for c in entry["cells"]:
        if c["status"] == "refuted":
            c["status"] = "certified"
    _restate(entry)
    _invalid(cert, "certified, but the exact bound")


def test_refuted_cell_with_a_forged_point_is_invalid(small_cert):
    """A refuted cell's point must replay: a point outside the cell or a wrong margin label is INVALID."""
    cert = copy.deepcopy(small_cert)
    cell = next(c for c in _refuted_problem(cert)["cells"] if c["status"] == "refuted")
    cell["point"] = [("41" if cell["bounds"][0][1] != "42" else "0"), *cell["point"][1:]]  # first coordinate moved
    _invalid(cert, "refuted, but")
    cert = copy.deepcopy(small_cert)
    cell = next(c for c in _refuted_problem(cert)["cells"] if c["status"] == "refuted")
    cell["margin"] = "no-such-margin"
    _invalid(cert, "is not a margin of the problem")


def test_deleted_problem_is_invalid(small_cert):
    cert = copy.deepcopy(small_cert)
    gone = _refuted_problem(cert)
    cert["problems"].remove(gone)
    _invalid(cert, "is missing")


def test_all_problems_deleted_is_invalid(small_cert):
    cert = copy.deepcopy(small_cert)
    cert["problems"] = []
    failures = _invalid(cert, "is missing")
    assert 2 == sum("is missing" in f for f in failures)


def test_duplicated_or_foreign_problem_is_invalid(small_cert):
    cert = copy.deepcopy(small_cert)
    cert["problems"].append(copy.deepcopy(cert["problems"][1]))
    _invalid(cert, "listed twice")
    cert = copy.deepcopy(small_cert)
    cert["problems"][0]["interpretation"] = {"lead.accel": "rule", "lead.clip": "none", "lead.index": "recursive"}
    _invalid(cert, "is not a problem the protocol, params and scope define", "is missing")


def test_restricted_scope_must_be_asked_for(small_cert):
    """A certificate of a restricted run is INVALID for a check of everything (the default)."""
    failures = _invalid(small_cert, "covers the claims", claims=None, rule_keys=None)
    assert any("--claim prediction-sound" in f for f in failures)


def test_scope_widened_in_the_file_is_invalid(small_cert):
    """Claiming in the file a wider scope than the cells cover leaves obligations (or problems) uncovered."""
    cert = copy.deepcopy(small_cert)
    cert["scope"]["rule_keys"] = ["single.hv", "single.iv.follower-iv"]
    _invalid(cert, "is missing", rule_keys=["single.hv", "single.iv.follower-iv"], claims=SCOPE["claims"])


def test_other_readings_in_the_file_are_invalid(small_cert):
    """Renaming the readings the file covers (scope and problems) does not make its cells cover them."""
    cert = copy.deepcopy(small_cert)
    cert["scope"]["interpretation"] = {"lead.clip": "none"}
    for p in cert["problems"]:
        p["interpretation"]["lead.clip"] = "none"
    _invalid(cert)


def test_stated_verdict_counts_and_hash_must_match(small_cert):
    cert = copy.deepcopy(small_cert)
    _refuted_problem(cert)["verdict"] = "certified"
    _invalid(cert, "the stated verdict")
    cert = copy.deepcopy(small_cert)
    cert["problems"][0]["summary"]["counts"]["certified"] += 1
    _invalid(cert, "the stated counts")
    cert = copy.deepcopy(small_cert)
    cert["protocol"]["hash"] = "0" * 16
    _invalid(cert, "definition hash")
    cert = copy.deepcopy(small_cert)
    cert["problems"][1]["obligations"] = []
    _invalid(cert, "the obligations")


def test_cell_removed_or_split_forged_is_invalid(small_cert):
    cert = copy.deepcopy(small_cert)
    entry = _refuted_problem(cert)
    del entry["cells"][0]
    _restate(entry)
    _invalid(cert)
    cert = copy.deepcopy(small_cert)
    entry = _refuted_problem(cert)
    entry["cells"][0]["root"] = [len(entry["edges"][0]), *entry["cells"][0]["root"][1:]]
    _invalid(cert, "outside the grid")
    cert = copy.deepcopy(small_cert)
    entry = _refuted_problem(cert)
    entry["edges"][0].insert(1, "1/1000")  # a root grid no cell list tiles
    _invalid(cert)


WRONG_TYPES: list[Any] = [None, True, 7, -1, 1e308, "x", "1" * 500, [], {}, [[]], {"a": 1}, [1, 2, 3]]
PATHS = [("format",), ("version",), ("protocol",), ("protocol", "id"), ("protocol", "hash"), ("protocol", "origin"),
         ("params",), ("params", "h"), ("params", "iv"), ("params", "hv", "v_max"), ("scope",), ("scope", "claims"),
         ("scope", "rule_keys"), ("scope", "interpretation"), ("scope", "box"), ("problems",), ("problems", 0),
         ("problems", 0, "claim"), ("problems", 0, "names"), ("problems", 0, "box"), ("problems", 0, "edges"),
         ("problems", 0, "cells"), ("problems", 0, "cells", 0), ("problems", 0, "cells", 0, "root"),
         ("problems", 0, "cells", 0, "splits"), ("problems", 0, "cells", 0, "bounds"),
         ("problems", 0, "cells", 0, "status"), ("problems", 0, "cells", 0, "point"),
         ("problems", 0, "cells", 0, "margin"), ("problems", 0, "summary"), ("problems", 0, "obligations"),
         ("problems", 0, "interpretation"), ("problems", 0, "verdict")]


def _set(doc: Any, path: tuple[Any, ...], value: Any) -> None:
    for k in path[:-1]:
        doc = doc[k]
    doc[path[-1]] = value


@pytest.mark.parametrize("path", PATHS, ids=lambda p: ".".join(map(str, p)))
def test_wrongly_typed_fields_are_never_a_traceback_nor_valid(small_cert, tmp_path, path):
    """Every field set to every wrong type: a malformed-file error naming a field, or INVALID; never VALID, never
    another exception."""
    from provesafe.certify.certificate import check_file

    original = small_cert
    for k in path:
        original = original[k]
    for value in WRONG_TYPES:
        if value == original and type(value) is type(original):
            continue
        if path == ("scope", "box") and value == {}:
            continue  # an empty box override is no override: the same certificate
        if path == ("scope", "interpretation") and value is None:
            continue  # "every reading": slow to rebuild; test_other_readings_in_the_file_are_invalid covers it
        cert = copy.deepcopy(small_cert)
        _set(cert, path, value)
        f = tmp_path / "c.json"
        f.write_text(json.dumps(cert))
        try:
            res = check_file(f, **SCOPE)
        except InvalidCertificate as exc:
            assert exc.field, exc.paragraph()
            continue
        assert not res.valid, (path, value)


def test_malformed_files_exit_2_naming_the_problem(capsys, tmp_path):
    """Huge integers, deep nesting, NaN, a folder, a missing file: exit 2, one paragraph, nothing modified."""
    cases = {"huge-int.json": '{"format": "provesafe-certificate", "version": ' + "9" * 5000 + "}",
             "deep.json": "[" * 100_000 + "]" * 100_000,
             "nan.json": '{"format": NaN}',
             "inf.json": '{"version": 1e999}',
             "list.json": "[]",
             "v1.json": json.dumps({"format": "provesafe-certificate", "version": 1}),
             "binary.json": "\udcff"}
    for name, text in cases.items():
        (tmp_path / name).write_text(text, encoding="utf-8", errors="surrogateescape")
    before = snapshot(tmp_path)
    for name in [*cases, "missing.json"]:
        run = cli(capsys, "certify", "--check", tmp_path / name)
        assert 2 == run.code, (name, run.err)
        assert "certificate file" in run.err
    (tmp_path / "dir.json").mkdir()
    assert 2 == cli(capsys, "certify", "--check", tmp_path / "dir.json").code
    with pytest.raises(InvalidCertificate) as err:
        load(tmp_path / "v1.json")
    assert "version" == err.value.field
    assert before == {k: v for k, v in snapshot(tmp_path).items()}


@pytest.mark.parametrize("value", ["1e999999999", "1/1" + "0" * 450, "1e-300"])
def test_absurd_numbers_in_the_certificate_params_are_refused_at_once(small_cert, value):
    import time

    cert = copy.deepcopy(small_cert)
    cert["params"]["h"] = value
    t0 = time.perf_counter()
    with pytest.raises(InvalidCertificate) as err:
        check(cert, **SCOPE)
    assert time.perf_counter() - t0 < 10
    assert "params.h" == err.value.field


def test_check_option_conflicts_are_errors(capsys, tmp_path, small_cert):
    f = tmp_path / "c.json"
    f.write_text(json.dumps(small_cert))
    for extra in (["--out", str(tmp_path / "o")], ["--resume"], ["--grid", "x.toml"], ["--cells", "3"],
                  ["--workers", "2"], ["--no-crosscheck"]):
        run = cli(capsys, "certify", "--check", f, *ARGS, *extra)
        assert 2 == run.code, extra
        assert "--check" in run.err
    assert not (tmp_path / "o").exists()


def test_check_cli_states_what_it_covers(capsys, tmp_path, small_cert):
    """The CLI VALID line says what is covered and which verdicts the cells give; a tampered file exits 1."""
    f = tmp_path / "c.json"
    f.write_text(json.dumps(small_cert))
    run = cli(capsys, "certify", "--check", f, *ARGS)
    assert 0 == run.code
    assert "VALID" in run.out and "covers: protocol lmk" in run.out and "the whole domain" in run.out
    assert "1 certified, 1 refuted" in run.out
    assert 1 == cli(capsys, "certify", "--check", f).code  # the default asks for every claim and rule row
    bad = copy.deepcopy(small_cert)
    bad["problems"] = []
    f.write_text(json.dumps(bad))
    run = cli(capsys, "certify", "--check", f, *ARGS)
    assert 1 == run.code and "INVALID" in run.out
    run = cli(capsys, "certify", "--check", tmp_path / "c.json", *ARGS, "--params", "paper",
              "--interpretation", "lead.clip=none")
    assert 1 == run.code and "readings" in run.out

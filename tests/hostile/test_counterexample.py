"""Counterexample files outside the model, tampered records and planted files never count as counterexamples."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from .conftest import cli, snapshot

ROOT = Path(__file__).resolve().parents[2]
BASE = ROOT / "counterexamples" / "lmk" / "invariant" / "e08d86d44d56.json"  # 2 IVs, 3 slots: a fast replay


def _doc() -> dict[str, Any]:
    """The committed file with a 2-slot MPC horizon (the same violation; a tenth of the replay cost), its
    (schema 1) hash recomputed."""
    from provesafe.hunt.counterexample import counterexample_from_dict

    doc = json.loads(BASE.read_text())
    doc["params"]["horizon"] = 2
    doc.pop("hash")
    doc["hash"] = counterexample_from_dict(doc).short_hash()
    return doc


def _write(tmp_path: Path, doc: dict[str, Any], name: str = "cx.json", keep_hash: bool = False) -> Path:
    if not keep_hash:
        doc.pop("hash", None)
    path = tmp_path / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc))
    return path


def _replay(capsys, path: Path) -> tuple[int, str]:
    before = snapshot(path.parent)
    run = cli(capsys, "replay", path)
    assert before == snapshot(path.parent)  # replay never modifies a file
    return run.code, run.out + run.err


def test_genuine_file_reproduces_side_by_side(capsys, tmp_path):
    code, text = _replay(capsys, _write(tmp_path, _doc(), keep_hash=True))
    assert 1 == code
    assert "REPRODUCES" in text and "recorded: 'invariant' at step 1" in text
    assert "replayed: 'invariant' at step 1" in text


OUTSIDE_MODEL = [
    ("scenario.vehicles[1].v", lambda d: d["scenario"]["vehicles"][1].update(v="100")),  # v_max = 42
    ("scenario.vehicles[0].v", lambda d: d["scenario"]["vehicles"][0].update(v="-1")),
    ("scenario.vehicles[1].x", lambda d: d["scenario"]["vehicles"][1].update(x=d["scenario"]["vehicles"][0]["x"])),
    ("scenario.vehicles[0].x", lambda d: d["scenario"]["vehicles"][0].update(x="10000000000")),
    ("scenario.leader.0[0].accel", lambda d: d["scenario"]["leader"]["0"][0].update(accel="-50")),
    ("scenario.leader.0[0].accel", lambda d: d["scenario"]["leader"]["0"][0].update(accel="9")),
    ("scenario.leader.1", lambda d: d["scenario"]["leader"].update({"1": [{"accel": "0", "slots": 1}]})),
    ("scenario.hv_actions.1", lambda d: d["scenario"]["hv_actions"].update({"1": [{"accel": "0", "slots": 1}]})),
    ("scenario.vehicles[1].target_lane", lambda d: d["scenario"]["vehicles"][1].update(target_lane=0)),
    ("scenario.vehicles[1].target_lane", lambda d: d["scenario"]["vehicles"][1].update(lane=1, target_lane=-1)),
    ("scenario.steps", lambda d: d["scenario"].update(steps=99_999)),
    ("violation.step", lambda d: d["violation"].update(step=50)),
    ("params.h", lambda d: d["params"].update(h="1e-300")),
    ("params.h", lambda d: d["params"].update(h="100")),
    ("params.iv.v_max", lambda d: d["params"]["iv"].update(v_max="1e308")),
    ("params.name", lambda d: d["params"].update(name="..")),
]


@pytest.mark.parametrize(("field", "edit"), OUTSIDE_MODEL, ids=[f for f, _ in OUTSIDE_MODEL])
def test_file_outside_the_model_is_refused_naming_the_field(capsys, tmp_path, field, edit):
    """A speed above v_max, an inadmissible acceleration, a shared start position, a lane change to the same
    lane, an absurd run length or params outside their ranges: exit 2, the field named, nothing replayed."""
    doc = _doc()
    edit(doc)
    code, text = _replay(capsys, _write(tmp_path, doc))
    assert 2 == code, text
    assert "MALFORMED" in text and field in text, text


def test_hv_acceleration_beyond_its_class_is_refused(capsys, tmp_path):
    doc = _doc()
    doc["scenario"]["vehicles"][1]["cls"] = "hv"
    doc["scenario"]["hv_actions"] = {"1": [{"accel": "-7", "slots": 2}]}  # a^h_min = -6
    code, text = _replay(capsys, _write(tmp_path, doc))
    assert 2 == code and "scenario.hv_actions.1[0].accel" in text


def test_front_iv_braking_harder_than_its_rule_allows_is_refused(capsys, tmp_path):
    """An IV followed by an HV brakes with a^h_min at most (Theorem 2 (ii)): -8 is not admissible for it."""
    doc = _doc()
    doc["scenario"]["vehicles"][1]["cls"] = "hv"
    code, text = _replay(capsys, _write(tmp_path, doc))
    assert 2 == code and "scenario.leader.0[0].accel" in text and "-6" in text


def test_start_outside_the_hypotheses_is_invalid(capsys, tmp_path):
    """A follower closer than its rule distance at step 0 'reproduces' a collision but is no counterexample."""
    doc = _doc()
    doc["property"] = "collision"
    doc["scenario"]["vehicles"][0].update(x="1", v="0")
    doc["scenario"]["vehicles"][1].update(x="0", v="30")
    code, text = _replay(capsys, _write(tmp_path, doc))
    assert 2 == code
    assert "INVALID" in text and "outside the theorems' hypotheses" in text and "REPRODUCES" not in text


@pytest.mark.parametrize(("what", "edit"), [
    ("margin", lambda v: v.update(margin="-1/2")),
    ("step", lambda v: v.update(step=2)),
    ("vehicle", lambda v: v.update(vehicle=0)),
])
def test_tampered_record_is_a_mismatch(capsys, tmp_path, what, edit):
    """A record whose margin, step or vehicle differs from the exact replay says MISMATCH (exit 2), both sides."""
    doc = _doc()
    edit(doc["violation"])
    code, text = _replay(capsys, _write(tmp_path, doc))
    assert 2 == code, text
    assert "MISMATCH" in text and "REPRODUCES" not in text
    assert "recorded:" in text and "replayed:" in text and f"{what}: recorded" in text


def test_tampered_property_is_a_mismatch(capsys, tmp_path):
    doc = _doc()
    doc["property"] = "collision"
    code, text = _replay(capsys, _write(tmp_path, doc))
    assert 2 == code and "MISMATCH" in text and "no 'collision' violation" in text


def test_hash_covers_the_violation(capsys, tmp_path):
    """Schema 2: editing the margin but keeping the hash is caught by the hash (exit 2, field 'hash')."""
    from provesafe.hunt.counterexample import SCHEMA, counterexample_from_dict

    cx = counterexample_from_dict(_doc())
    doc = {**cx.to_dict(), "schema": SCHEMA}
    doc["hash"] = cx.__class__(**{**cx.__dict__, "schema": SCHEMA}).short_hash()
    good = _write(tmp_path, json.loads(json.dumps(doc)), "good.json", keep_hash=True)
    assert 1 == _replay(capsys, good)[0]
    doc["violation"]["margin"] = "-1/2"
    code, text = _replay(capsys, _write(tmp_path, doc, "bad.json", keep_hash=True))
    assert 2 == code and "key hash" in text


def test_legacy_file_with_tampered_margin_is_a_mismatch(capsys, tmp_path):
    """A schema-1 file (hash without the violation) with an edited margin still fails: MISMATCH."""
    doc = _doc()
    assert doc["schema"].endswith("/1")
    doc["violation"]["margin"] = "-1/2"
    code, text = _replay(capsys, _write(tmp_path, doc, keep_hash=True))
    assert 2 == code and "MISMATCH" in text


@pytest.mark.parametrize("text", ["[" * 50_000 + "]" * 50_000, '{"schema": ' + "1" * 6000 + "}",
                                  '{"schema": NaN}', "\x00\x01", "", '{"a": 1, "a": 2}'])
def test_hostile_json_is_refused(capsys, tmp_path, text):
    path = tmp_path / "cx.json"
    path.write_text(text)
    code, out = _replay(capsys, path)
    assert 2 == code and "MALFORMED" in out


def test_a_repeated_key_is_refused_not_silently_resolved(capsys, tmp_path):
    """{"d0.sign": "raw", "d0.sign": "floor"} would keep the last reading silently."""
    text = json.dumps(_doc()).replace('"choices": {}', '"choices": {"d0.sign": "raw", "d0.sign": "floor"}')
    assert "d0.sign" in text
    path = tmp_path / "cx.json"
    path.write_text(text)
    code, out = _replay(capsys, path)
    assert 2 == code and "appears twice" in out


def test_planted_files_never_make_a_property_known(tmp_path):
    """The hunt's replay phase (the report's --known folder) ignores a planted file: outside the model, outside
    the hypotheses, or a record that does not match the replay."""
    from provesafe.catalog import get_protocol
    from provesafe.hunt.phases import replay_stored
    from provesafe.interpretations import Interpretation
    from provesafe.params import load_params

    folder = tmp_path / "known"
    doc = _doc()
    doc["property"] = "collision"
    doc["scenario"]["vehicles"][1]["v"] = "100"  # a follower at 100 m/s with v_max = 42
    _write(folder / "lmk" / "collision", doc, "fast.json")
    doc = _doc()
    doc["property"] = "collision"
    doc["scenario"]["vehicles"][0].update(x="1", v="0")
    doc["scenario"]["vehicles"][1].update(x="0", v="30")
    _write(folder / "lmk" / "collision", doc, "close.json")
    doc = _doc()
    doc["violation"]["step"] = 2
    _write(folder / "lmk" / "invariant", doc, "moved.json")
    phase = replay_stored(get_protocol("lmk"), [load_params("paper")], Interpretation(), folder,
                          ("collision", "invariant"))
    assert [] == phase.known("collision")
    assert [] == phase.known("invariant")
    assert any(s.error and "scenario.vehicles[1].v" in s.error for s in phase.stored)


def test_report_names_the_stored_files_it_ignored(tmp_path):
    from provesafe.catalog import get_protocol
    from provesafe.report.stages import seed_known

    folder = tmp_path / "known"
    doc = _doc()
    doc["scenario"]["vehicles"][1]["v"] = "100"
    _write(folder / "lmk" / "invariant", doc, "fast.json")
    (folder / "lmk" / "invariant" / "junk.json").write_text("[" * 10_000)
    ignored: list[str] = []
    n = seed_known(str(folder), get_protocol("lmk"), tmp_path / "out", multi_lane=False, ignored=ignored)
    assert 0 == n
    assert 2 == len(ignored) and any("fast.json" in i and "v_max" in i for i in ignored)
    assert not (tmp_path / "out").exists()


def test_a_malformed_stored_file_does_not_stop_a_hunt_replay_phase(tmp_path):
    """A deeply nested JSON file in the hunt's folder is reported, not fatal."""
    from provesafe.catalog import get_protocol
    from provesafe.hunt.phases import replay_stored
    from provesafe.interpretations import Interpretation
    from provesafe.params import load_params

    bad = tmp_path / "lmk" / "collision" / "deep.json"
    bad.parent.mkdir(parents=True)
    bad.write_text("[" * 100_000 + "]" * 100_000)
    phase = replay_stored(get_protocol("lmk"), [load_params("paper")], Interpretation(), tmp_path, ("collision",))
    assert 1 == len(phase.stored) and phase.stored[0].error and "nested" in phase.stored[0].error

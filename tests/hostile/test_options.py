"""Conflicting options and repeated readings are errors (exit 2), never a silent choice; shipped names stay
shipped."""

from __future__ import annotations

import pytest

from .conftest import cli, params_file, snapshot, write


@pytest.mark.parametrize("command", ["prove", "certify", "hunt", "report", "simulate"])
def test_a_repeated_ambiguity_is_an_error(capsys, tmp_path, command):
    """d0.sign=raw,d0.sign=floor would silently keep the last one."""
    args = [command, *(["two-vehicle"] if command == "simulate" else []),
            "--interpretation", "d0.sign=raw,d0.sign=floor"]
    if command == "report":
        args += ["--out", str(tmp_path / "r")]
    run = cli(capsys, *args)
    assert 2 == run.code
    assert "--interpretation" in run.err and "twice" in run.err
    assert not (tmp_path / "r").exists()


def test_audit_params_and_grid_conflict(capsys, tmp_path):
    p = params_file(tmp_path)
    run = cli(capsys, "audit", "d0-margin", "--params", p, "--grid", "provesafe/data/grids/grid-example.toml",
              "--out", tmp_path / "a")
    assert 2 == run.code and "--grid" in run.err and "--params" in run.err
    assert not (tmp_path / "a").exists()


@pytest.mark.parametrize(("stages", "words"), [("", "names no stage"), (" , ", "names no stage"),
                                               ("prove,prove", "twice"), ("prove,nope", "'nope' is not a stage")])
def test_report_stages_must_name_stages(capsys, tmp_path, stages, words):
    run = cli(capsys, "report", "--stages", stages, "--out", tmp_path / "r")
    assert 2 == run.code and "--stages" in run.err and words in run.err
    assert not (tmp_path / "r").exists()


def test_report_known_without_hunt_is_an_error(capsys, tmp_path):
    (tmp_path / "k").mkdir()
    run = cli(capsys, "report", "--stages", "prove", "--known", tmp_path / "k", "--out", tmp_path / "r")
    assert 2 == run.code and "--known" in run.err


def test_update_readme_with_a_grid_is_an_error(capsys, tmp_path):
    readme = write(tmp_path / "README.md", "<!-- summary:start -->\n<!-- summary:end -->\n")
    run = cli(capsys, "report", "--grid", "provesafe/data/grids/grid-example.toml", "--update-readme", readme,
              "--out", tmp_path / "r")
    assert 2 == run.code and "--update-readme" in run.err
    bad = write(tmp_path / "NOMARKERS.md", "no markers\n")
    run = cli(capsys, "report", "--update-readme", bad, "--out", tmp_path / "r")
    assert 2 == run.code and "summary markers" in run.err
    assert "no markers\n" == bad.read_text()


@pytest.mark.parametrize("flag", [["--out", "x"], ["--exact"]])
def test_simulate_fig4_options_it_cannot_honour(capsys, tmp_path, flag):
    run = cli(capsys, "simulate", "fig4", *flag)
    assert 2 == run.code and flag[0] in run.err


@pytest.mark.parametrize("name", ["d0-margin", "lmk-repaired", "hardest-prediction", "lmk"])
def test_a_user_variant_cannot_take_a_shipped_name(capsys, tmp_path, name):
    """Its counterexamples and results would otherwise be taken for the shipped variant's."""
    v = write(tmp_path / "mine.toml", f'name = "{name}"\nextends = "lmk"\n[distances]\n'
              'D0 = "(v**2 - vL**2)/(-2*a) + (v - vL)*h - a*h**2/2 + d_min + 5"\n')
    before = snapshot(tmp_path)
    run = cli(capsys, "prove", "--variant", v)
    assert 2 == run.code and "key name" in run.err and name in run.err
    assert before == snapshot(tmp_path)


def test_the_shipped_variant_itself_still_loads(capsys):
    from provesafe.catalog import get_protocol
    from provesafe.protocols import shipped_variants

    for name, path in shipped_variants().items():
        assert name == get_protocol(str(path)).id == get_protocol(name).id

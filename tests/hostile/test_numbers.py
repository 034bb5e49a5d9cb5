"""Numbers and expressions are bounded at parse time: no hang, no overflow, no traceback, the field named."""

from __future__ import annotations

import time

import pytest

from .conftest import PAPER, cli, params_file, snapshot, write

HUGE = [
    ("h = 0.01", "h = 1e999999999", "h"),
    ("h = 0.01", "h = 1e-999999999", "h"),
    ("h = 0.01", "h = 1e-300", "h"),
    ("h = 0.01", "h = 1e308", "h"),
    ("h = 0.01", "h = 1e-7", "h"),
    ("h = 0.01", "h = 11", "h"),
    ("h = 0.01", 'h = "1/1' + "0" * 5000 + '"', "h"),
    ("h = 0.01", "h = 0." + "0" * 70 + "1", "h"),
    ("d_min = 2", "d_min = " + "9" * 5000, "d_min"),  # > 4300 digits: Python's int() limit
    ("d_min = 2", "d_min = " + "9" * 200, "d_min"),
    ("d_min = 2", "d_min = 1e400", "d_min"),
    ("horizon = 10", "horizon = 1e999999999", "horizon"),
    ("v_max = 42\n[hv]", "v_max = 1e308\n[hv]", "iv.v_max"),
    ("a_min = -8", "a_min = -1e9", "iv.a_min"),
    ("lane_width = 3.7", "lane_width = 1e50", "lane_width"),
    ("vehicle_length = 4.5", "vehicle_length = 1e30", "vehicle_length"),
]


@pytest.mark.parametrize(("old", "new", "key"), HUGE, ids=[f"{k}={n[len(k) + 3:][:20]}" for _, n, k in HUGE])
def test_absurd_numbers_are_refused_at_once(capsys, tmp_path, old, new, key):
    p = params_file(tmp_path, old, new)
    t0 = time.perf_counter()
    run = cli(capsys, "prove", "--params", p, "--obligation", "d0.floor")
    assert time.perf_counter() - t0 < 10
    assert 2 == run.code, run.err
    assert f"key {key}" in run.err


def test_ranges_say_why(capsys, tmp_path):
    run = cli(capsys, "prove", "--params", params_file(tmp_path, "h = 0.01", "h = 1e-7"))
    assert "[1/1000000, 10]" in run.err and "microsecond" in run.err
    run = cli(capsys, "prove", "--params", params_file(tmp_path, "h = 0.01", "h = 1e-300"))
    assert "key h = '1E-300'" in run.err and "exponent" in run.err


def test_grid_with_a_huge_exponent_is_refused(capsys, tmp_path):
    g = write(tmp_path / "g.toml", PAPER.replace("d_min = 2", "d_min = [2, 1e999999999]"))
    t0 = time.perf_counter()
    run = cli(capsys, "certify", "--grid", g, "--out", tmp_path / "o")
    assert time.perf_counter() - t0 < 10
    assert 2 == run.code and "key d_min" in run.err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("text", ["x = [" * 5000 + "]" * 5000, "h = " + "1" * 5000, "\x00"])
def test_hostile_toml_is_refused(capsys, tmp_path, text):
    p = write(tmp_path / "p.toml", text)
    run = cli(capsys, "prove", "--params", p)
    assert 2 == run.code and "params file" in run.err


VARIANTS = {
    "list-distance": ('[rules."single.hv"]\ndistance = ["D0"]\n', "rules.single.hv.distance"),
    "list-a": ('[rules."single.hv"]\na = ["a_h"]\n', "rules.single.hv.a"),
    "list-condition": ('[conditions."iv.i"]\ndistance = ["D0"]\n', "conditions.iv.i.distance"),
    "sqrt-negative": ('[distances]\nD0 = "sqrt(v*v - vL*vL)*h + d_min"\n', "distances.D0"),
    "divide-by-zero": ('[distances]\nD0 = "v*v*h/(v - vL) + d_min"\n', "distances.D0"),
    "divide-by-speed": ('[distances]\nds = "v*h + d_min - a*a*h*h*h/v"\n', "distances.ds"),
    "prediction-pole": ('[prediction]\nspeed = "vL + a*h/(k - 3)"\nadvance = "vL + a*h"\n', "prediction.speed"),
    "huge-constant": ('[distances]\nD0 = "' + "9" * 300 + '*v*h + d_min"\n', "distances.D0"),
    "huge-toml-int": ("description = " + "1" * 5000 + "\n", None),
    "deep-toml": ("x = " + "[" * 3000 + "]" * 3000 + "\n", None),
}


@pytest.mark.parametrize("case", list(VARIANTS))
def test_bad_variant_is_refused_before_any_engine(capsys, tmp_path, case):
    """A distance given as a list, a root of a quantity negative somewhere on the domain, a denominator that is 0
    somewhere, absurd constants: exit 2, the key named, before any engine runs."""
    body, key = VARIANTS[case]
    v = write(tmp_path / "v.toml", 'name = "mine"\nextends = "lmk"\n' + body)
    before = snapshot(tmp_path)
    for command in (["prove", "--obligation", "d0.floor"], ["simulate", "two-vehicle", "--short"],
                    ["hunt", "--max-examples", "1", "--no-write"], ["certify", "--cells", "1"]):
        run = cli(capsys, *command, "--variant", v)
        assert 2 == run.code, run.err
        assert "variant file" in run.err
        if key:
            assert f"key {key}" in run.err, run.err
    assert before == snapshot(tmp_path)


def test_real_expressions_on_the_domain_are_accepted(tmp_path):
    """Roots of quantities that are never negative and denominators that are never 0 pass (sympy's sign
    assumptions or exact intervals): the check does not reject sound variants."""
    from provesafe.catalog import get_protocol
    from provesafe.domain import check_domain
    from provesafe.params import load_params
    from provesafe.protocols import shipped_variants

    v = write(tmp_path / "ok.toml", 'name = "ok"\nextends = "lmk"\n[distances]\n'
              'D0 = "sqrt(Max(0, v*v - vL*vL))*h + sqrt((v - vL)**2)*h + d_min + v**2/(-2*a) + v*v*h/(v + vL + 1)"\n'
              '[prediction]\nspeed = "vL + a*h/(k + 1)"\nadvance = "vL + a*h"\n')
    paper = load_params("paper")
    check_domain(get_protocol(str(v)), paper)
    for name in ["lmk", *shipped_variants()]:
        check_domain(get_protocol(name), paper)


def test_witness_is_exact_and_named(capsys, tmp_path):
    v = write(tmp_path / "v.toml", 'name = "mine"\nextends = "lmk"\n[distances]\nD0 = "v*v*h/(v - vL) + d_min"\n')
    run = cli(capsys, "prove", "--variant", v)
    assert "division by v - vL" in run.err and "v=" in run.err and "vL=" in run.err


@pytest.mark.parametrize("name", ["..", ".", ".hidden", "a/b", "../../etc", "-x", "a..b", ""])
def test_params_name_is_a_safe_file_name(capsys, tmp_path, name):
    """A params name becomes a path component (proofs/<protocol>/<name>/): '..' and friends are refused."""
    p = params_file(tmp_path, 'name = "paper"', f'name = "{name}"')
    out = tmp_path / "proofs"
    run = cli(capsys, "prove", "--params", p, "--obligation", "d0.floor", "--write-proofs", out)
    assert 2 == run.code and "key name" in run.err
    assert not out.exists() and not (tmp_path / "lmk").exists()


def test_grid_name_is_a_safe_file_name(capsys, tmp_path):
    text = PAPER.replace('name = "paper"', 'name = ".."').replace("d_min = 2", "d_min = [2, 3]")
    g = write(tmp_path / "g.toml", text)
    run = cli(capsys, "certify", "--grid", g, "--out", tmp_path / "o")
    assert 2 == run.code and "key name" in run.err

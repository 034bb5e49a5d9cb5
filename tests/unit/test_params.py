"""Params: loading, exact values, validation with physical meaning, grids."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import pytest

from provesafe.errors import InvalidParams
from provesafe.params import load_grid, load_params

GOOD = """
name = "t"
h = 0.01
d_min = 2
horizon = 10
lane_width = 3.7
[iv]
a_min = -8
a_max = 4
v_max = 42
[hv]
a_min = -6
a_max = 4
v_max = 42
"""


def write(tmp_path: Path, text: str, name: str = "p.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_paper_params_are_the_papers_values() -> None:
    """The shipped paper params hold Section IV's numbers, exactly."""
    p = load_params("paper")
    assert Fraction(1, 100) == p.h
    assert Fraction(2) == p.d_min
    assert (Fraction(-8), Fraction(-6)) == (p.a_i, p.a_h)
    assert (Fraction(4), Fraction(42)) == (p.iv.a_max, p.iv.v_max)
    assert 10 == p.horizon


def test_decimals_are_read_exactly(tmp_path: Path) -> None:
    """0.01 in TOML is exactly 1/100, not the nearest binary float."""
    assert Fraction(1, 100) == load_params(write(tmp_path, GOOD)).h


def test_rational_strings_are_accepted(tmp_path: Path) -> None:
    """A "p/q" string is an exact value."""
    assert Fraction(1, 3) == load_params(write(tmp_path, GOOD.replace("h = 0.01", 'h = "1/3"'))).h


BAD = [
    ("h = 0.01", "h = 0", "h"),
    ("h = 0.01", "h = -0.01", "h"),
    ("d_min = 2", "d_min = -1", "d_min"),
    ("horizon = 10", "horizon = 0", "horizon"),
    ("horizon = 10", "horizon = 2.5", "horizon"),
    ("lane_width = 3.7", "lane_width = 0", "lane_width"),
    ("a_min = -8", "a_min = 3.0", "iv.a_min"),
    ("a_min = -6", "a_min = -9", "iv.a_min"),  # HV brakes harder than IV: a_i < a_h violated
    ("a_max = 4\nv_max = 42\n[hv]", "a_max = -1\nv_max = 42\n[hv]", "iv.a_max"),
    ("v_max = 42\n[hv]", "v_max = 0\n[hv]", "iv.v_max"),
    ("h = 0.01", "h = nan", "h"),
    ("h = 0.01", "h = inf", "h"),
    ("h = 0.01", 'h = "fast"', "h"),
    ("h = 0.01", "h = true", "h"),
    ("h = 0.01", "hh = 0.01", "hh"),
    ("h = 0.01", "h = 0.01\nd_mni = 3", "d_mni"),
    ("h = 0.01", "h = [0.01, 0.02]", "h"),
    ("h = 0.01\n", "", "h"),
    ("[iv]\na_min = -8", "[iv]\na_mni = -8", "iv.a_mni"),
]


@pytest.mark.parametrize(("old", "new", "key"), BAD)
def test_bad_params_name_the_key(tmp_path: Path, old: str, new: str, key: str) -> None:
    """Each bad value raises InvalidParams whose message names the key."""
    text = GOOD.replace(old, new, 1)
    assert text != GOOD
    with pytest.raises(InvalidParams) as info:
        load_params(write(tmp_path, text))
    assert key in info.value.paragraph()


def test_unknown_key_suggests_the_closest_name(tmp_path: Path) -> None:
    """A misspelt key gets a 'did you mean' hint."""
    with pytest.raises(InvalidParams) as info:
        load_params(write(tmp_path, GOOD.replace("d_min = 2", "d_mni = 2")))
    assert "Did you mean 'd_min'" in info.value.paragraph()


def test_invalid_toml_is_reported(tmp_path: Path) -> None:
    """A syntax error in the file is a clear error, not a traceback."""
    with pytest.raises(InvalidParams) as info:
        load_params(write(tmp_path, "h = = 1"))
    assert "not valid TOML" in info.value.paragraph()


def test_missing_file_is_reported(tmp_path: Path) -> None:
    """A missing file names the path."""
    with pytest.raises(InvalidParams) as info:
        load_params(tmp_path / "nope.toml")
    assert "does not exist" in info.value.paragraph()


def test_grid_is_a_cartesian_product(tmp_path: Path) -> None:
    """Lists expand as a Cartesian product; scalars are held."""
    text = GOOD.replace("h = 0.01", "h = [0.01, 0.02]").replace("d_min = 2", "d_min = [0, 1, 2]")
    grid = load_grid(write(tmp_path, text))
    assert 6 == len(grid)
    assert {(Fraction(1, 100), Fraction(0)), (Fraction(1, 50), Fraction(2))} <= {(p.h, p.d_min) for p in grid}
    assert 6 == len({p.name for p in grid})


def test_grid_members_are_validated(tmp_path: Path) -> None:
    """A grid with one bad combination is rejected, naming the key."""
    text = GOOD.replace("h = 0.01", "h = [0.01, -1]")
    with pytest.raises(InvalidParams) as info:
        load_grid(write(tmp_path, text))
    assert "h" in info.value.paragraph()


def test_shipped_grid_loads() -> None:
    """The shipped example grid expands to 6 sets."""
    from provesafe.params import DATA_DIR

    assert 6 == len(load_grid(DATA_DIR / "grids" / "grid-example.toml"))


def test_a_reading_that_makes_the_same_claims_as_another_is_left_out() -> None:
    """d0.initial=floored with d0.sign=floor is d0.initial=as-mpc's reading: no engine decides it twice, but a
    user who names both explicitly gets it."""
    from provesafe.interpretations import Interpretation, readings

    rs = [r.choices for r in readings(["d0.initial", "d0.sign"])]
    assert {"d0.initial": "floored", "d0.sign": "floor"} not in rs
    assert {"d0.initial": "as-mpc", "d0.sign": "floor"} in rs
    assert {"d0.initial": "floored", "d0.sign": "raw"} in rs
    both = Interpretation({"d0.initial": "floored", "d0.sign": "floor"})
    assert [both.choices] == [r.choices for r in readings(["d0.initial", "d0.sign"], both)]


def test_decel_names_the_rule_rows_decelerations():
    """Params.decel: the deceleration a rule row's ``a`` names; anything else is an error, not a default."""
    p = load_params("paper")
    assert (p.decel("a_i"), p.decel("a_h")) == (p.iv.a_min, p.hv.a_min)
    with pytest.raises(ValueError):
        p.decel("a_max")

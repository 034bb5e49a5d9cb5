"""Variant files: overrides reach the protocol; hostile or ill-formed files are rejected."""

from __future__ import annotations

from pathlib import Path

import pytest
import sympy as sp

from provesafe.catalog import get_protocol
from provesafe.errors import InvalidVariant
from provesafe.protocols import shipped_variants
from provesafe.variant import load_variant
from provesafe.vocabulary import SYM


def write(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "v.toml"
    path.write_text('name = "t"\nextends = "lmk"\ndescription = "test"\n' + body)
    return path


def test_shipped_variants_load() -> None:
    """Every shipped variant loads and differs from the paper's protocol."""
    base = get_protocol("lmk").hash()
    for name in shipped_variants():
        assert base != get_protocol(name).hash()


def test_distance_override_reaches_the_protocol(tmp_path: Path) -> None:
    """A D0 override replaces the paper's D0 and keeps the others."""
    p = load_variant(write(tmp_path, '[distances]\nD0 = "v*h + d_min"\n'))
    assert SYM["v"] * SYM["h"] + SYM["d_min"] == p.distances["D0"].expr
    assert get_protocol("lmk").distances["D1"].expr == p.distances["D1"].expr


def test_rule_override_and_new_distance(tmp_path: Path) -> None:
    """A new distance can be defined and used by a rule-table row."""
    body = ('[distances.D2]\nargs = ["v", "a"]\nexpr = "v**2/(-2*a) + d_min"\n'
            '[rules."single.hv"]\ndistance = "D2"\na = "a_h"\n')
    p = load_variant(write(tmp_path, body))
    assert "D2" == p.rule("single.hv").distance
    assert sp.simplify(p.rule_distance("single.hv") - (SYM["v"] ** 2 / (-2 * SYM["a_h"]) + SYM["d_min"])) == 0


def test_prediction_override(tmp_path: Path) -> None:
    """A prediction override is used instead of the lead.index reading."""
    p = load_variant(write(tmp_path, '[prediction]\nspeed = "vL + a*h"\nadvance = "vL + a*h"\nclip = false\n'))
    speed, advance = p.leader_prediction()
    assert SYM["vL"] + SYM["a"] * SYM["h"] == speed == advance


HOSTILE = [
    ('[distances]\nD0 = "__import__(\'os\').system(\'touch /tmp/provesafe_pwned\')"\n', "distances.D0"),
    ('[distances]\nD0 = "().__class__"\n', "distances.D0"),
    ('[distances]\nD0 = "lambda: 0"\n', "distances.D0"),
    ('[distances]\nD0 = "open(\'f\')"\n', "distances.D0"),
    ('[distances]\nD0 = "v.real"\n', "distances.D0"),
    ('[distances]\nD0 = "v"\n', "distances.D0"),  # a speed, not a length
    ('[distances]\nD0 = "v*h + v"\n', "distances.D0"),  # mixed dimensions
    ('[distances]\nD0 = "x*h"\n', "distances.D0"),  # unknown symbol
    ('[distances]\nD0 = 3\n', "distances.D0"),
    ('[distances]\nD9 = "v*h"\n', "distances.D9"),  # new distance without args
    ('[rules."single.hv"]\ndistance = "D7"\n', "rules.single.hv.distance"),
    ('[rules."single.hv"]\na = "a_x"\n', "rules.single.hv.a"),
    ('[rules."nope"]\ndistance = "D0"\n', "rules.nope"),
    ('[prediction]\nspeed = "vL*h"\nadvance = "vL*h"\n', "prediction.speed"),
    ('[prediction]\nclip = "yes"\n', "prediction.clip"),
    ('[conditions."iv.i"]\nextra = "v"\n', "conditions.iv.i"),
    ('colour = "red"\n', "colour"),
]


@pytest.mark.parametrize(("body", "field"), HOSTILE)
def test_bad_variants_are_rejected_naming_the_field(tmp_path: Path, body: str, field: str) -> None:
    """Each hostile or ill-formed variant raises InvalidVariant naming the field; nothing runs."""
    with pytest.raises(InvalidVariant) as info:
        load_variant(write(tmp_path, body))
    assert field in info.value.paragraph()
    assert not Path("/tmp/provesafe_pwned").exists()


def test_unknown_base_is_rejected(tmp_path: Path) -> None:
    """extends must name a known protocol."""
    path = tmp_path / "v.toml"
    path.write_text('name = "t"\nextends = "lkm"\n')
    with pytest.raises(InvalidVariant) as info:
        load_variant(path)
    assert "Did you mean 'lmk'" in info.value.paragraph()


def test_variant_cannot_take_a_builtin_id(tmp_path: Path) -> None:
    """A variant named like the paper's protocol is rejected."""
    path = tmp_path / "v.toml"
    path.write_text('name = "lmk"\nextends = "lmk"\n')
    with pytest.raises(InvalidVariant):
        load_variant(path)

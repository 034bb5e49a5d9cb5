"""The paper's distances: units, known values, protocol lookups."""

from __future__ import annotations

import sympy as sp

from provesafe.catalog import get_protocol
from provesafe.dims import dimension
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.vocabulary import LENGTH, SYM

P = load_params("paper")
LMK = get_protocol("lmk")
R = sp.Rational


def value(name: str, interp: Interpretation | None = None, **args: object) -> sp.Expr:
    return sp.nsimplify(LMK.call(name, interp, **{k: sp.sympify(v) for k, v in args.items()}).xreplace(P.subs()))


def test_every_distance_is_a_length() -> None:
    """Every term of every distance of the paper is a length (m)."""
    for d in LMK.distances.values():
        assert LENGTH == dimension(d.expr)


def test_every_interpretation_of_a_distance_is_a_length() -> None:
    """The d0.sign and ds.dmin readings keep the distances lengths."""
    for sign in ("raw", "clip0", "floor"):
        for dmin in ("quoted", "with-dmin"):
            interp = Interpretation({"d0.sign": sign, "ds.dmin": dmin})
            for name in LMK.distances:
                assert LENGTH == dimension(LMK.distance(name, interp).expr)


def test_d0_at_equal_speeds_is_dmin_minus_half_a_h2() -> None:
    """D0(v, v, a) = d_min - a h^2/2 (the remark after eq. (6))."""
    assert R(2) + R(8, 2) / 10**4 == value("D0", v=5, vL=5, a=SYM["a_i"])


def test_d0_known_value() -> None:
    """D0(10, 5, -8) by hand: (100-25)/16 + 5*0.01 + 8*0.0001/2 + 2."""
    assert R(75, 16) + R(5, 100) + R(4, 10**4) + 2 == value("D0", v=10, vL=5, a=SYM["a_i"])


def test_d0_can_be_negative_in_the_raw_reading() -> None:
    """A stopped follower behind a fast leader has a negative D0 (raw reading)."""
    assert value("D0", v=0, vL=42, a=SYM["a_i"]) < 0
    assert 0 == value("D0", Interpretation({"d0.sign": "clip0"}), v=0, vL=42, a=SYM["a_i"])


def test_ds_known_value() -> None:
    """d_s(10, -6) = 100/12 + 0.1 + 0.0003."""
    assert R(100, 12) + R(1, 10) + R(3, 10**4) == value("ds", v=10, a=SYM["a_h"])


def test_d1_known_value() -> None:
    """D1(5, 5) by hand from eq. (8)."""
    expected = R(25, 12) - R(25, 16) - R(3, 2) * 2 * R(1, 10**4) * R(5, 8) / R(1, 100) + R(3, 10**4) + 2
    assert expected == value("D1", v=5, vL=5)


def test_rule_table_follows_theorem_2() -> None:
    """An IV followed by an HV keeps D1 and brakes with a_h; followed by an IV, D0 with a_i."""
    assert ("D1", "a_h") == (LMK.rule("single.iv.follower-hv").distance, LMK.rule("single.iv.follower-hv").a)
    assert ("D0", "a_i") == (LMK.rule("single.iv.follower-iv").distance, LMK.rule("single.iv.follower-iv").a)
    assert "single.iv.follower-hv" == LMK.rule_key("single", "iv", "iv", "hv")
    assert "single.hv" == LMK.rule_key("single", "hv", "iv", None)
    assert "multi.iv.leader-hv" == LMK.rule_key("multi", "iv", "hv", "iv")
    assert "multi.iv.yield" == LMK.rule_key("multi", "iv", "iv", "iv", yielding=True)


def test_leader_prediction_readings_differ() -> None:
    """The three readings of lead.index give three different predictions at k = 1."""
    from provesafe.protocol import K

    advances = set()
    for index in ("recursive", "hold", "shifted"):
        _, adv = LMK.leader_prediction(Interpretation({"lead.index": index, "lead.clip": "none"}))
        advances.add(sp.expand(adv.xreplace({K: 1})))
    assert 3 == len(advances)


def test_protocol_hash_is_stable_and_changes_with_the_definition() -> None:
    """The hash is the same for the same definition and differs for a variant."""
    assert get_protocol("lmk").hash() == LMK.hash()
    assert get_protocol("d0-margin").hash() != LMK.hash()

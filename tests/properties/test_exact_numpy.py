"""Exact and numpy evaluations of every distance agree on random exact inputs."""

from __future__ import annotations

from fractions import Fraction

from hypothesis import given
from hypothesis import strategies as st

from provesafe.catalog import get_protocol
from provesafe.compile import exact_function, numpy_function
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.vocabulary import SYM

P = load_params("paper")
LMK = get_protocol("lmk")
speeds = st.fractions(min_value=0, max_value=42, max_denominator=1000)
readings = st.sampled_from([Interpretation({"d0.sign": s}) for s in ("raw", "clip0", "floor")])


def compiled(name: str, interp: Interpretation):  # type: ignore[no-untyped-def]
    d = LMK.distance(name, interp)
    args = {s: SYM[s] for s in d.args}
    if "a" in args:
        args["a"] = SYM["a_i"]
    e = d.call(**args).xreplace(P.subs())
    names = [s for s in d.args if s != "a"]
    return exact_function(e, names), numpy_function(e, names), len(names)


@given(v=speeds, vL=speeds, interp=readings, name=st.sampled_from(["D0", "D1", "ds"]))
def test_exact_and_numpy_agree(v: Fraction, vL: Fraction, interp: Interpretation, name: str) -> None:
    """The Fraction evaluator and the numpy function give the same value within 1e-9 m."""
    exact, fast, n = compiled(name, interp)
    args = (v, vL)[:n]
    e = exact(*args)
    assert isinstance(e, Fraction)
    assert abs(float(e) - float(fast(*(float(x) for x in args)))) <= 1e-9 * (1 + abs(float(e)))

"""The scenario space as a Hypothesis strategy, and the space's public names in one import.

``scenarios(space)`` is the Hypothesis strategy of ``Case`` over a ``ScenarioSpace`` (for property tests
of the engines). The space itself is split by concept: ``space`` (the space and its drawing), ``terms``
(kinds, bounds, grids, value sets, rule table), ``single_lane`` and ``multilane_kinds`` (the kinds),
``behaviours`` (front-vehicle and HV actions), ``choosers`` (uniform and scripted samplers), ``mixture``
(the hunter's boundary/uniform mixture) and ``corners`` (the protocol-derived corner examples).
"""

from __future__ import annotations

from typing import Any

from .choosers import Chooser, RandomChooser, ScriptedChooser
from .mixture import HypothesisChooser, uniform_index
from .space import ScenarioSpace
from .terms import DEFAULT_KINDS, IV_CHOICES, KINDS, MULTI_LANE_KINDS, SINGLE_LANE_KINDS, SLACK_MAX, Case

__all__ = ["DEFAULT_KINDS", "IV_CHOICES", "KINDS", "MULTI_LANE_KINDS", "SINGLE_LANE_KINDS", "SLACK_MAX", "Case",
           "Chooser", "HypothesisChooser", "RandomChooser", "ScenarioSpace", "ScriptedChooser", "scenarios",
           "uniform_index"]


def scenarios(space: ScenarioSpace) -> Any:
    """A Hypothesis strategy of ``Case`` over *space* (composite over the same choices)."""
    from hypothesis import strategies as st

    @st.composite
    def _cases(draw: Any) -> Case:
        return space.draw(_DrawChooser(draw))

    return _cases()


class _DrawAdapter:
    """``st.composite``'s draw in the shape of ``st.data()`` (``draw(strategy, label=...)``)."""

    def __init__(self, draw: Any) -> None:
        self._draw = draw

    def draw(self, strategy: Any, label: str | None = None) -> Any:
        return self._draw(strategy)


class _DrawChooser(HypothesisChooser):
    def __init__(self, draw: Any) -> None:
        super().__init__(_DrawAdapter(draw))

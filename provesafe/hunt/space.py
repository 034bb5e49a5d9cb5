"""The hunter's scenario space, built from the Protocol and the Params.

One definition of the space serves two samplers: the hunter (``mixture.HypothesisChooser``, which
shrinks towards the first option of every choice, and ``choosers.ScriptedChooser`` for the corner
examples) and uniform random search (``choosers.RandomChooser``, the baseline of ``random_search``).
The space is drawn by kind (``single_lane``, ``multilane_kinds``) from its terms (``terms``: bounds,
grids, value sets, rule table) and the vehicles' behaviours (``behaviours``); ``corners`` holds the
protocol-derived corner examples.

THE SPACE (what the theorems range over, with stated bounds):

* kinds: single-lane chains (``SINGLE_LANE_KINDS``) and multi-lane worlds (``MULTI_LANE_KINDS``);
* speeds: any value of the 1/100 m/s grid of [0, v_max];
* gaps: every follower's gap is the distance its rule-table row asks for (``claims.initial_distance``
  with the params substituted: the initial condition of Theorems 1-2, or of the multi-lane following
  protocol) plus a slack on the 1/1000 m grid of [0, ``SLACK_MAX``] = [0, 20 m];
* the front vehicle: 1-4 piecewise-constant segments, accelerations on the 1/4 m/s^2 grid of its
  admissible range (from the deceleration its row allows: a^h_min for a front IV followed by an HV,
  Theorem 2 (ii)), each 1..max_steps slots; or no segment (it keeps its speed);
* HVs: the nominal driver or 1-3 segments of any acceleration of [a^h_min, a_max] (clipped into the
  HV rule by the simulator); multi-lane: a lane-change request (turn light on) at a drawn slot;
* the IV's choice among feasible MPC solutions (``brake``, ``max-feasible``, ``min-feasible``,
  ``optimal``): the theorems claim safety for any feasible solution;
* the run length: the segments plus a tail of 0..max_steps slots, capped at max_steps.

Random search draws every dimension uniformly. The hunter draws the same dimensions from a mixture
(``HypothesisChooser.number``): half of its draws of a field prefer special values (``Chooser.number``'s
specials: gap exactly at the distance or 10^-6 m inside it, speeds v_max, 0, a few slots of braking,
cruise speeds) or values just inside a boundary, half are uniform on the field's grid, so the
interior of every range keeps about half the baseline's density. It also prefers constructions
inside the space (``Chooser.bias``: equal speeds, brake to rest at the hardest admissible
deceleration, accelerate then brake, stop-and-go, an HV closing in at a_max), and runs the protocol-derived corner
examples first (``corners``). Random search never sees those preferences, so it samples the space itself, not the
hunter's view of it.
"""

from __future__ import annotations

from .choosers import Chooser
from .multilane_kinds import draw_multilane
from .single_lane import draw_single_lane
from .terms import MULTI_LANE_KINDS, Case, SpaceTerms


class ScenarioSpace(SpaceTerms):
    """Everything the hunter may draw for one protocol, interpretation and list of params (the terms
    of ``SpaceTerms``), and the drawing itself.

    kinds: scenario kinds (SINGLE_LANE_KINDS); max_steps: cap on the slots of a scenario (keep runs
    short so many run); iv_choices: the IVs' choices among feasible MPC solutions.
    """

    def draw(self, c: Chooser) -> Case:
        """One scenario, every dimension asked of *c*: params, kind, then the kind's own draw."""
        p = c.choice(self.params, "params") if len(self.params) > 1 else self.params[0]
        kind = c.choice(self.kinds, "kind")
        if kind in MULTI_LANE_KINDS:
            return draw_multilane(self, c, p, kind)
        return draw_single_lane(self, c, p, kind)

"""mpc.status.solve_quietly drops cvxpy's 'inaccurate' warning (the status says it) and nothing else."""

import warnings

from provesafe.mpc.status import solve_quietly


class _Problem:
    def __init__(self, message: str) -> None:
        self.message = message
        self.options: dict[str, object] = {}

    def solve(self, **options: object) -> None:
        self.options = options
        warnings.warn(self.message, UserWarning, stacklevel=1)


def test_the_inaccurate_warning_is_dropped_and_the_options_passed() -> None:
    p = _Problem("Solution may be inaccurate. Try another solver, ...")
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        solve_quietly(p, solver="CLARABEL", tol_feas=1e-9)
    assert [] == [str(w.message) for w in seen]
    assert {"solver": "CLARABEL", "tol_feas": 1e-9} == p.options


def test_other_warnings_still_reach_the_user() -> None:
    p = _Problem("something else went wrong")
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        solve_quietly(p)
    assert ["something else went wrong"] == [str(w.message) for w in seen]

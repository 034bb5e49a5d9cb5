"""provesafe: audit safety protocols for mixed traffic of human-driven and automated vehicles.

The public facade: the names a user imports.
"""

from __future__ import annotations

__version__ = "0.1.0"

from .errors import ProvesafeError  # noqa: E402
from .interpretations import AMBIGUITIES, Interpretation  # noqa: E402
from .params import Params, VehicleClass, load_grid, load_params  # noqa: E402
from .protocol import Protocol  # noqa: E402
from .protocols import get_protocol  # noqa: E402
from .verdict import EngineResult, ObligationResult, Verdict  # noqa: E402

__all__ = [
    "AMBIGUITIES",
    "EngineResult",
    "Interpretation",
    "ObligationResult",
    "Params",
    "Protocol",
    "ProvesafeError",
    "Verdict",
    "VehicleClass",
    "__version__",
    "get_protocol",
    "load_grid",
    "load_params",
]

"""provesafe: audit safety protocols for mixed traffic of human-driven and automated vehicles.

The public facade: the names a user imports.
"""

from __future__ import annotations

__version__ = "0.1.0"

from .errors import ProvesafeError
from .interpretations import AMBIGUITIES, Interpretation
from .params import Params, VehicleClass, load_grid, load_params
from .protocol import Protocol
from .protocols import get_protocol
from .verdict import EngineResult, ObligationResult, Verdict

__all__ = [
    "AMBIGUITIES",
    "EngineResult",
    "Interpretation",
    "ObligationResult",
    "Params",
    "Protocol",
    "ProvesafeError",
    "VehicleClass",
    "Verdict",
    "__version__",
    "get_protocol",
    "load_grid",
    "load_params",
]

"""provesafe: audit safety protocols for mixed traffic of human-driven and automated vehicles.

The public facade: the names a user imports.
"""

from __future__ import annotations

from ._version import __version__
from .catalog import get_protocol
from .errors import ProvesafeError
from .interpretations import AMBIGUITIES, Interpretation
from .params import Params, VehicleClass, load_grid, load_params
from .protocol import Protocol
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

"""Engine 1, ``provesafe prove``: decide the paper's claims exactly (proved / refuted / unknown).

Public API: ``run_prove`` (obligations x interpretations -> EngineResult), ``write_proofs``
(proofs/<protocol>/<params>/), ``SPECS`` (the obligations).
"""

from __future__ import annotations

from .engine import run_prove
from .obligations import SPECS
from .proofs import write_proofs

__all__ = ["SPECS", "run_prove", "write_proofs"]

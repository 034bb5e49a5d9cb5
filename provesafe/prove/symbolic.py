"""Symbolic-parameter mode of ``provesafe prove`` (``--symbolic``): every obligation decided for all
admissible parameters. The engine lives in ``provesafe.prove.parametric``; this module is its entry point
(``run_symbolic``, called by ``engine.run_prove(symbolic=True)``)."""

from __future__ import annotations

from .parametric.run import run_symbolic

__all__ = ["run_symbolic"]

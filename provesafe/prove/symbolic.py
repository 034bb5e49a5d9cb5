"""Symbolic-parameter mode of ``provesafe prove`` (``--symbolic``): every obligation decided for all
admissible parameters. The engine lives in ``provesafe.prove.parametric``; this module re-exports its
entry points (``run_symbolic`` per obligation, ``run_prove_symbolic`` for the CLI's ``prove --symbolic``)."""

from __future__ import annotations

from .parametric.run import run_prove_symbolic, run_symbolic

__all__ = ["run_prove_symbolic", "run_symbolic"]

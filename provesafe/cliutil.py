"""Shared pieces of the command line: common options, loading, output, progress.

Each engine has a ``command.py`` with ``register(subparsers)``; ``provesafe.cli`` collects them.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any, TypeVar

from .errors import UsageError
from .interpretations import Interpretation
from .params import Params, load_grid, load_params
from .protocol import Protocol

T = TypeVar("T")


def add_common(parser: argparse.ArgumentParser, *, grid: bool = False, fmt: tuple[str, ...] = ("text", "json")) -> None:
    """Add --params (and --grid), --variant, --interpretation and --format."""
    if grid:
        group = parser.add_mutually_exclusive_group()
        group.add_argument("--params", metavar="P", help="a params TOML file or a shipped name (default: paper)")
        group.add_argument("--grid", metavar="G", help="a grid TOML file (lists expanded as a Cartesian product)")
    else:
        parser.add_argument("--params", metavar="P", help="a params TOML file or a shipped name (default: paper)")
    parser.add_argument("--variant", metavar="V", help="a variant TOML file or shipped variant name (default: the "
                        "paper's protocol lmk)")
    parser.add_argument("--interpretation", metavar="I", default=None,
                        help="'default', or AMBIGUITY=READING[,...] (see provesafe list); default: every reading "
                             "the claim depends on")
    parser.add_argument("--format", choices=fmt, default="text", help="output format (default: text)")


@dataclass
class Common:
    protocol: Protocol
    params: list[Params]
    interpretation: Interpretation | None
    fmt: str


def load_common(args: argparse.Namespace) -> Common:
    """Load the protocol, parameter set(s) and interpretation named by the common options."""
    from .catalog import get_protocol
    from .domain import check_domain

    protocol = get_protocol(args.variant) if getattr(args, "variant", None) else get_protocol("lmk")
    params = load_grid(args.grid) if getattr(args, "grid", None) else [load_params(args.params or "paper")]
    interp = Interpretation.parse(args.interpretation) if getattr(args, "interpretation", None) else None
    for p in params:  # every expression real and finite on the admissible domain, before any engine runs
        check_domain(protocol, p)
    return Common(protocol, params, interp, getattr(args, "format", "text"))


def emit(fmt: str, payload: Any, text: str) -> None:
    """Print one JSON object (``--format json``) or the text."""
    if fmt == "json":
        sys.stdout.write(json.dumps(payload, indent=2, default=str) + "\n")
    else:
        sys.stdout.write(text if text.endswith("\n") else text + "\n")


def positive_int(name: str, value: str, *, maximum: int = 10**9) -> int:
    """Validate a whole-number flag."""
    try:
        n = int(value)
    except (TypeError, ValueError):
        raise UsageError("must be a whole number", field=name, value=value) from None
    if n < 1 or n > maximum:
        raise UsageError(f"must be from 1 to {maximum}", field=name, value=value)
    return n


def progress(items: Iterable[T], description: str, total: int | None = None) -> Iterator[T]:
    """A progress bar on a terminal (stderr); silent when not a terminal."""
    if not sys.stderr.isatty():
        yield from items
        return
    from rich.progress import Progress

    with Progress(transient=True) as bar:
        task = bar.add_task(description, total=total)
        for item in items:
            yield item
            bar.advance(task)

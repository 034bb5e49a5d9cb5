"""The ``provesafe`` command line (see DESIGN.md: list, prove, certify, simulate, hunt, replay, report, audit).

Exit codes: 0 nothing refuted; 1 something refuted or a counterexample found; 2 bad input or usage;
3 undecided where a decision was required. Bad input never shows a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from . import __version__
from .errors import EXIT_BAD_INPUT, ProvesafeError, UsageError

ENGINE_COMMANDS = (
    "provesafe.listing",
    "provesafe.prove.command",
    "provesafe.certify.command",
    "provesafe.sim.command",
    "provesafe.hunt.command",
    "provesafe.report.command",
)


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as a ProvesafeError (exit 2, one paragraph)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{message}", hint=f"Run '{self.prog} --help' for the options.")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="provesafe", description="Audit safety protocols for mixed traffic: prove, certify, hunt, "
                     "report. The paper's protocol is 'lmk'.")
    parser.add_argument("--version", action="version", version=f"provesafe {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in ENGINE_COMMANDS:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:  # an engine not built yet
            if exc.name and name.startswith(exc.name):
                continue
            raise
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if not getattr(args, "command", None):
            parser.print_help()
            return EXIT_BAD_INPUT
        code = args.func(args)
        return int(code or 0)
    except ProvesafeError as exc:
        sys.stderr.write(f"provesafe: error: {exc.paragraph()}\n")
        return exc.exit_code
    except KeyboardInterrupt as exc:  # SIGINT, or SIGTERM during a report (report.build.Interrupted)
        sys.stderr.write("provesafe: interrupted; results already written are complete.\n")
        return 128 + int(getattr(exc, "signum", 2))
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())

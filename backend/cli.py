"""``rtm``: the command-line entry point (headless, same engine as the GUI).

Each subcommand lives in its own module under :mod:`backend.commands` and
registers itself with :func:`register`; this file only wires them together.
Exit codes: 0 done, 2 bad input (message on stderr), 3 limit reached
(partial result), others as documented by each command.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import importlib
import os
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

from backend import __version__
from backend.commands._common import EXIT_BAD_INPUT, UsageError

if TYPE_CHECKING:  # loaded only by the command that starts one
    from backend.analysis.early_search import EarlySearch

# Modules under backend/commands that provide ``register(subparsers)``.
COMMAND_MODULES = (
    "analyze",
    "gspn",
    "reliability",
    "evaluate",
    "learn",
    "run",
    "export_runs",
    "conformance",
    "task_server",
    "zenoh_router",
    "serve",
    "schema",
)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse's own exit code 2, our wording
        self.print_usage(sys.stderr)
        print(f"rtm: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


# The analyses that run once and exit, starting no process of their own
# (the service, the task server and `rtm run` start others, which would
# inherit the setting).
_ONE_BLAS_THREAD = ("analyze", "gspn", "reliability", "evaluate", "conformance")


def _one_blas_thread(command: str | None) -> None:
    """Ask OpenBLAS for one thread in a one-shot analysis, unless the user chose.

    OpenBLAS starts a thread per core when numpy is imported: measured
    30-40 ms of wall and about 60 ms of CPU per process on a two-core
    machine, a tenth of ``rtm analyze`` on a net of half a million markings,
    and the second core taken from the analysis' own threads. These commands
    do no dense linear algebra large enough to gain from it (their solvers
    are sparse). Only before numpy is loaded: an in-process caller (a test)
    keeps its environment untouched.
    """
    if command not in _ONE_BLAS_THREAD or "numpy" in sys.modules:
        return
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser with every subcommand, or with just ``only`` (start-up
    speed: a command's module imports its engine, scipy included)."""
    parser = _Parser(prog="rtm", description="Petri net models of robotic tasks")
    parser.add_argument("--version", action="version", version=f"rtm {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in [only] if only else COMMAND_MODULES:
        try:
            module = importlib.import_module(f"backend.commands.{name}")
        except ModuleNotFoundError as err:
            if err.name == f"backend.commands.{name}":
                continue  # command not built yet
            raise
        module.register(sub)
    return parser


def _chosen_module(argv: Sequence[str]) -> str | None:
    first = next((a for a in argv if not a.startswith("-")), None)
    if first is None:
        return None
    name = first.replace("-", "_")
    return name if name in COMMAND_MODULES else None


def _start_early(command: str | None, argv: list[str]) -> EarlySearch | None:
    """Work a command begins before its own module loads (that module imports
    pydantic and the document models, a quarter second): ``rtm analyze``
    starts the search of its net file on a second core
    (:mod:`backend.analysis.early_search`). The command's namespace gets it
    as ``early_search``."""
    if command != "analyze":
        return None
    from backend.analysis.early_search import from_argv

    return from_argv(argv[argv.index(command) + 1 :])


def main(argv: Sequence[str] | None = None, start_early: bool = False) -> int:
    """Run one command. ``start_early``: let it begin work before its module
    loads (the program does; an in-process caller such as a test need not)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    command = _chosen_module(argv)
    _one_blas_thread(command)
    early = _start_early(command, argv) if start_early else None
    parser = build_parser(command)
    args = parser.parse_args(argv, namespace=argparse.Namespace(early_search=early))
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    try:
        return int(args.func(args) or 0)
    except UsageError as err:
        print(f"rtm {args.command}: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # e.g. `rtm schema | head`
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("rtm: interrupted", file=sys.stderr)
        return 130


# Commands whose process has nothing left to do once main() returns: their
# output is on stdout/stderr, any file they write is closed (and renamed in
# place) before that, and a thread of theirs still running then is a search
# the report called off (its result is never read).
_QUICK_EXIT = ("analyze",)


def run() -> None:
    """The ``rtm`` program (console script, ``python -m backend.cli``): main(),
    then the process' exit with its code.

    A command in ``_QUICK_EXIT`` runs without the cyclic garbage collector
    and ends the process with ``os._exit`` once its output is flushed,
    skipping the interpreter's teardown of every module and object
    (measured: about 50 ms of CPU after ``rtm analyze``, a fifth of the whole
    process on a tiny net; it frees nothing the system would not free
    anyway). The collector would walk, again and again, the tens of
    thousands of objects the imports leave alive for the whole process (80
    collections, 15-20 ms on a tiny net) and those of a large flow basis
    (2 of the 7 s of CPU of a ring of 100,000 places); the analysis keeps its
    data in numpy arrays and plain containers, which reference counting
    frees (peak RSS measured unchanged: philo14 765 MB, the ring 444-449 MB).
    """
    quick = _chosen_module(sys.argv[1:]) in _QUICK_EXIT
    if quick:
        gc.disable()
    code = main(start_early=True)
    if quick:
        for stream in (sys.stdout, sys.stderr):
            # closed, or its reader gone (`rtm analyze net | head`)
            with contextlib.suppress(OSError, ValueError):
                stream.flush()
        os._exit(code)
    raise SystemExit(code)


if __name__ == "__main__":
    run()

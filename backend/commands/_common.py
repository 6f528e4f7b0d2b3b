"""Helpers shared by the subcommands: loading nets, printing JSON, exit codes,
argparse value types."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the net model loads numpy: only when a command reads a net
    from backend.petri.document import NetDocument

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_LIMIT = 3


class UsageError(Exception):
    """Bad input from the command line: printed on stderr, exit code 2."""


def add_command(
    sub: argparse._SubParsersAction, name: str, summary: str, description: str | None = None
) -> argparse.ArgumentParser:
    """Subcommand ``name``: ``summary`` in ``rtm --help``, ``description``
    (a line, or the command module's docstring with its line breaks kept)
    atop its own ``--help``."""
    return sub.add_parser(
        name,
        help=summary,
        description=description,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def add_zenoh_config_option(p: argparse.ArgumentParser, session: str) -> None:
    """``--zenoh-config FILE.json5``: the Zenoh configuration file (TLS,
    mTLS, access control; docs/taskserver-protocol.md) of the Zenoh
    ``session`` the command opens."""
    p.add_argument(
        "--zenoh-config",
        default=None,
        metavar="FILE.json5",
        help=f"a Zenoh configuration file for {session} (TLS/mTLS, access control)",
    )


def add_net_command(
    sub: argparse._SubParsersAction,
    name: str,
    summary: str,
    description: str | None = None,
    *,
    metavar: str | None = None,
    json_flag: bool = True,
) -> argparse.ArgumentParser:
    """A subcommand that reads one net (``file``: JSON or PNML, opened with
    :func:`load_document`) and, with ``json_flag``, prints one JSON object
    under ``--json``."""
    p = add_command(sub, name, summary, description)
    p.add_argument("file", metavar=metavar, help="net document (JSON or PNML)")
    if json_flag:
        p.add_argument("--json", action="store_true", help="print one JSON object")
    return p


def load_document(path: str) -> NetDocument:
    from backend.petri.errors import NetError
    from backend.petri.io import load_net_file

    if not Path(path).exists():
        raise UsageError(f"{path}: no such file")
    try:
        return load_net_file(path)
    except NetError as err:
        raise UsageError(str(err)) from None


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if hasattr(value, "item") and callable(value.item):  # numpy scalars
        return _jsonable(value.item())
    return value


def print_json(obj: Any) -> None:
    # One string from the C encoder: json.dump streams through the pure-Python
    # encoder, one write per token (seconds for a report of 100,000 places).
    sys.stdout.write(json.dumps(_jsonable(obj), allow_nan=False))
    sys.stdout.write("\n")
    sys.stdout.flush()


def eprint(*parts: object) -> None:
    print(*parts, file=sys.stderr)


def non_negative_int(value: str) -> int:
    """argparse type: an integer >= 0 (argparse turns the error into exit 2)."""
    try:
        n = int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {value!r}") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {n}")
    return n


def positive_int(value: str) -> int:
    """argparse type: an integer >= 1."""
    n = non_negative_int(value)
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {n}")
    return n


def fraction(value: str) -> float:
    """argparse type: a number in [0, 1]."""
    try:
        x = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {value!r}") from None
    if not 0.0 <= x <= 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1], got {value}")
    return x

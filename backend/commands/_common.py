"""Helpers shared by the subcommands: loading nets, printing JSON, exit codes."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

from backend.petri.document import NetDocument
from backend.petri.errors import NetError
from backend.petri.io import load_net_file

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_LIMIT = 3


class UsageError(Exception):
    """Bad input from the command line: printed on stderr, exit code 2."""


def load_document(path: str) -> NetDocument:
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
    json.dump(_jsonable(obj), sys.stdout, allow_nan=False)
    sys.stdout.write("\n")
    sys.stdout.flush()


def eprint(*parts: object) -> None:
    print(*parts, file=sys.stderr)

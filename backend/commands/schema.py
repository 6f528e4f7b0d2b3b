"""``rtm schema``: print the JSON Schema of the net document."""

from __future__ import annotations

import argparse

from backend.commands._common import print_json
from backend.petri.document import json_schema


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("schema", help="print the JSON Schema of the net document")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    print_json(json_schema())
    return 0

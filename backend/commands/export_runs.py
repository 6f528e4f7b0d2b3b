"""``rtm export-runs``: runs as XES or CSV event logs, or an MCAP recording.

Either from run logs printed by ``rtm run --json`` (one file per run, one
trace each)::

    rtm export-runs run1.jsonl run2.jsonl --format xes -o runs.xes

or from a service's data directory: every run of a net, oldest first
(``--net-id``), or one run (``--run-id``)::

    rtm export-runs --data DIR --net-id puma_pick_and_place -o runs.xes
    rtm export-runs --data DIR --run-id RUN --format mcap -o run.mcap

An MCAP recording needs the run's net (``--net NET.json`` for a log file)
and takes the Puma driver's trace with ``--robot-trace``. Without ``-o``
the export goes to standard output. Exit codes: 0 done, 2 bad input.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from pydantic import JsonValue

from backend.commands._common import UsageError, add_command, load_document
from backend.commands.run_outputs import atomic_write
from backend.executor.records import json_lines
from backend.export import TraceInfo, csv_stream, log_events, mcap_stream, read_trace, xes_stream
from backend.petri.errors import NetError

if TYPE_CHECKING:  # the store is imported when --data asks for it
    from backend.store import Store


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(sub, "export-runs", "runs as XES/CSV event logs or an MCAP recording", __doc__)
    p.add_argument("logs", nargs="*", metavar="LOG.jsonl", help="run logs of rtm run --json")
    p.add_argument("--format", choices=("xes", "csv", "mcap"), default="xes")
    p.add_argument("-o", "--output", metavar="FILE", help="write here (default: standard output)")
    p.add_argument("--data", metavar="DIR", help="a service's data directory")
    p.add_argument("--net-id", help="with --data: every run of this net")
    p.add_argument("--run-id", help="with --data: this run")
    p.add_argument("--net", metavar="NET", help="the runs' net document (MCAP of a log file)")
    p.add_argument("--robot-trace", metavar="TRACE", help="the Puma driver's trace (MCAP)")
    p.set_defaults(func=run)


def _log_records(path: str) -> Iterator[dict[str, JsonValue]]:
    try:
        with open(path, encoding="utf-8") as lines:
            for i, record in json_lines(lines):
                if not isinstance(record, dict) or "type" not in record or "seq" not in record:
                    raise UsageError(f"{path}: line {i}: not a run record (type, seq, t)")
                yield record
    except NetError as err:  # a line that is not JSON
        raise UsageError(f"{path}: {err}") from None
    except OSError as err:
        raise UsageError(f"{path}: cannot read ({err.strerror})") from None


def _first(path: str) -> dict[str, JsonValue]:
    first = next(_log_records(path), None)
    if first is None or first.get("type") != "run_started":
        raise UsageError(f"{path}: a run log starts with a run_started record")
    return first


def _from_logs(args: argparse.Namespace) -> Iterator[bytes]:
    for path in args.logs:
        if not Path(path).is_file():
            raise UsageError(f"{path}: no such file")
    infos = []
    for path in args.logs:
        first = _first(path)
        infos.append(
            TraceInfo(
                run_id=str(first.get("run_id") or Path(path).stem),
                net=first.get("net"),
                seed=first.get("seed"),
                policy=first.get("policy"),
                origin_unix_s=first.get("t_unix_origin") or 0.0,
            )
        )
    if args.format == "mcap":
        if len(args.logs) != 1 or not args.net:
            raise UsageError("--format mcap records one run: give one log and --net NET")
        doc = load_document(args.net)
        origin = infos[0].origin_unix_s
        robot = read_trace(args.robot_trace, origin) if args.robot_trace else None
        return mcap_stream(_log_records(args.logs[0]), doc, origin, robot)
    stream = xes_stream if args.format == "xes" else csv_stream
    traces = (
        (info, log_events(_log_records(path), info.origin_unix_s))
        for info, path in zip(infos, args.logs, strict=True)
    )
    return (c.encode("utf-8") for c in stream(traces))


def _from_store(args: argparse.Namespace) -> Iterator[bytes]:
    from backend.services.container import DB_NAME
    from backend.services.exports import ROBOT_TRACE, RunExports
    from backend.services.runs import RunManager
    from backend.store import NotFound, Store

    db = Path(args.data) / DB_NAME
    if not db.is_file():
        raise UsageError(f"--data {args.data}: no rtm store ({DB_NAME}) in it")
    if bool(args.net_id) == bool(args.run_id):
        raise UsageError("with --data give exactly one of --net-id NET or --run-id RUN")
    if args.net_id and args.format == "mcap":
        raise UsageError("--format mcap records one run: give --run-id")
    trace = Path(args.robot_trace) if args.robot_trace else Path(args.data) / ROBOT_TRACE
    store = Store(db)
    try:
        exports = RunExports(RunManager(store), trace)
        if args.run_id:
            export = exports.run(args.run_id, args.format)
        else:
            export = exports.net(args.net_id, args.format, 0, 1 << 62)
    except NotFound as err:
        store.close()
        raise UsageError(str(err)) from None
    return _closing(export.chunks, store)


def _closing(chunks: Iterator[bytes], store: Store) -> Iterator[bytes]:
    """The chunks, the store closed after the last one (or on an early stop)."""
    try:
        yield from chunks
    finally:
        store.close()


def run(args: argparse.Namespace) -> int:
    if args.data and args.logs:
        raise UsageError("give run logs or --data DIR, not both")
    if not args.data and not args.logs:
        raise UsageError("nothing to export: give run logs (rtm run --json) or --data DIR")
    if (args.net_id or args.run_id) and not args.data:
        raise UsageError("--net-id and --run-id read a service's store: give --data DIR")
    try:
        chunks = _from_store(args) if args.data else _from_logs(args)
        if args.output:
            atomic_write(args.output, chunks)
        else:
            out = sys.stdout.buffer
            for c in chunks:
                out.write(c)
            out.flush()
    except NetError as err:
        raise UsageError(str(err)) from None
    return 0

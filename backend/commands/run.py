"""``rtm run``: execute a net headlessly against its PN Task Servers.

Prints every run record (``--json``: one JSON line each, else one readable
line). Exit codes: 0 the net reached a dead or a goal marking; 2 bad input
(net, location file, an action with no server, a non-exclusive conflict);
3 stopped by ``--max-firings`` or ``--timeout``; 4 a task server cannot be
reached (the message names it and its address).
"""

from __future__ import annotations

import argparse
import asyncio
import math
import sys
import time

from pydantic import BaseModel

from backend.analysis.conflicts import never_enabled_together
from backend.commands._common import EXIT_LIMIT, UsageError, add_net_command, eprint, load_document
from backend.commands.run_outputs import RunOutputs, add_output_arguments
from backend.commands.run_policy import RunPolicy, add_policy_arguments
from backend.executor.actions import RoutingBackend
from backend.executor.driver import Driver
from backend.executor.interpreter import Interpreter
from backend.executor.locations import load_locations
from backend.executor.records import FanOutSink, JsonLinesSink
from backend.export import TraceInfo
from backend.petri.errors import NetError
from backend.services.task_clients import task_server_clients
from backend.taskserver.client import TaskServerUnreachable

EXIT_UNREACHABLE = 4


def register(sub: argparse._SubParsersAction) -> None:
    p = add_net_command(
        sub, "run", "execute a net against its task servers", metavar="FILE", json_flag=False
    )
    p.add_argument("--locations", required=True, metavar="LOC.toml", help="location file")
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of every random choice of the run (action selection, exploration; default 0)",
    )
    add_policy_arguments(p)
    p.add_argument("--json", action="store_true", help="print records as JSON lines")
    p.add_argument(
        "--accept-priority",
        action="store_true",
        help="accept non-exclusive conflicts, resolved by priority then declaration order",
    )
    p.add_argument("--max-firings", type=int, default=None, help="stop after N firings (exit 3)")
    p.add_argument("--timeout", type=float, default=None, help="stop after S seconds (exit 3)")
    p.add_argument(
        "--clear-fences-after",
        type=float,
        default=None,
        metavar="S",
        help="lift the fence of an action whose task server was lost once S seconds pass "
        "without the server confirming it gone (default: wait for the server)",
    )
    p.add_argument(
        "--markings", action="store_true", help="add marking_after to every firing record"
    )
    p.add_argument(
        "--connect-timeout", type=float, default=3.0, help="seconds to reach each task server"
    )
    add_output_arguments(p)
    p.set_defaults(func=run)


def _human(record: BaseModel) -> None:
    data = record.model_dump(exclude_none=True)
    seq, t, kind = data.pop("seq"), data.pop("t"), data.pop("type")
    detail = " ".join(f"{k}={v}" for k, v in data.items() if v not in ([], {}, False))
    sys.stdout.write(f"{seq:>5} {t:9.3f}s {kind:<16} {detail}\n")
    sys.stdout.flush()


def run(args: argparse.Namespace) -> int:
    doc = load_document(args.file)
    if args.max_firings is not None and args.max_firings < 1:
        raise UsageError("--max-firings must be at least 1")
    # NaN passes every comparison and a negative time is no limit: refuse both.
    for flag, value in (
        ("--timeout", args.timeout),
        ("--connect-timeout", args.connect_timeout),
        ("--clear-fences-after", args.clear_fences_after),
    ):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise UsageError(f"{flag} must be a finite number of seconds > 0, got {value}")
    choice = RunPolicy(args, doc)
    outputs = RunOutputs.from_args(args)
    printer = JsonLinesSink(sys.stdout) if args.json else _human
    try:
        locations = load_locations(args.locations)
        locations.check(doc)
        interp = Interpreter(
            doc,
            policy=choice.policy,
            seed=args.seed,
            sink=FanOutSink(printer, outputs.sink) if outputs.sink else printer,
            wall_clock=time.time,
            policy_name=choice.name,
            accept_priority=args.accept_priority,
            server_for=locations.server_for,
            max_firings=args.max_firings,
            record_markings=args.markings,
            exempt_conflicts=never_enabled_together(doc),
        )
    except NetError as err:
        raise UsageError(str(err)) from None
    clients = task_server_clients(doc, locations, args.connect_timeout)
    driver = Driver(interp, RoutingBackend(clients), clear_fences_after_s=args.clear_fences_after)

    async def main() -> str | None:
        try:
            await driver.connect()
        except TaskServerUnreachable as err:
            for client in clients.values():
                await client.close()
            eprint(f"rtm run: {err}")
            return None
        return await driver.run(timeout_s=args.timeout, connect=False)

    reason = asyncio.run(main())
    if reason is None:
        outputs.close()
        return EXIT_UNREACHABLE
    choice.save()
    try:
        outputs.write(
            doc,
            TraceInfo(
                run_id=interp.run_id,
                net=doc.name or None,
                seed=args.seed,
                policy=choice.name,
                origin_unix_s=interp.t_unix_origin or 0.0,
            ),
        )
    finally:
        outputs.close()
    if reason in ("dead", "goal"):
        return 0
    eprint(f"rtm run: run ended ({reason}) before a dead or goal marking")
    return EXIT_LIMIT

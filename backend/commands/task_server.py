"""``rtm task-server``: run a PN Task Server (paper IV.B) as its own process.

Prints ``rtm task-server NAME listening on ws://HOST:PORT`` once ready. The
shared token comes from ``[server] token`` in the task description, else
from the environment variable RTM_TASK_SERVER_TOKEN, else it is generated
and printed once (``token: ...``). Binds 127.0.0.1 unless told otherwise;
off loopback (its host, or a Zenoh locator's) it refuses (exit 2) a token
from the examples or one shorter than 32 characters (docs/security.md).

``--transport zenoh`` serves the same protocol on a Zenoh session instead
(docs/taskserver-protocol.md, "Zenoh"): ``--connect LOCATOR`` in client mode
through a router, or ``--listen LOCATOR`` in peer mode; ``--zenoh-config``
adds a Zenoh configuration file (TLS, mTLS, access control). It prints
``rtm task-server NAME listening on zenoh MODE LOCATOR key rtm/task-server/NAME``.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import secrets
import signal
from collections.abc import Awaitable, Callable

from backend.commands._common import UsageError, add_zenoh_config_option
from backend.taskserver.config import (
    ConfigError,
    is_loopback_host,
    load_config,
    token_weakness,
)
from backend.taskserver.server import TaskServer

TOKEN_ENV = "RTM_TASK_SERVER_TOKEN"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("task-server", help="run a PN Task Server for the executor")
    p.add_argument("--config", required=True, metavar="TASKS.toml", help="task description file")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8765, help="port (0: any free port)")
    p.add_argument(
        "--transport",
        choices=("websocket", "zenoh"),
        default="websocket",
        help="websocket (default: --host/--port) or zenoh (--connect or --listen)",
    )
    p.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="LOCATOR",
        help="zenoh: a router to connect to in client mode (e.g. tcp/127.0.0.1:7447)",
    )
    p.add_argument(
        "--listen",
        action="append",
        default=[],
        metavar="LOCATOR",
        help="zenoh: an endpoint to listen on in peer mode (e.g. tcp/127.0.0.1:7448)",
    )
    add_zenoh_config_option(p, "--transport zenoh")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        config = load_config(args.config)
    except ConfigError as err:
        raise UsageError(str(err)) from None
    if not 0 <= args.port <= 65535:
        raise UsageError(f"--port {args.port}: must be between 0 and 65535")
    token = config.server.token or os.environ.get(TOKEN_ENV)
    if not token:
        token = secrets.token_urlsafe(24)
        print(f"token: {token}", flush=True)
    elif (exposed := _off_loopback(args)) and (weak := token_weakness(token)):
        source = "[server] token" if config.server.token else TOKEN_ENV
        raise UsageError(
            f"{exposed}: the task server would be reachable off loopback, "
            f"but its token ({source}) {weak}"
        )
    server = TaskServer(config, token)
    if args.transport == "zenoh":
        return _run_zenoh(args, server)
    if args.connect or args.listen or args.zenoh_config:
        raise UsageError("--connect, --listen and --zenoh-config need --transport zenoh")

    try:
        _serve_until_signalled(
            server, lambda ready, stop: server.serve(args.host, args.port, ready=ready, stop=stop)
        )
    except OSError as err:
        raise UsageError(
            f"cannot listen on {args.host}:{args.port}: {err.strerror or err}"
        ) from None
    return 0


def _run_zenoh(args: argparse.Namespace, server: TaskServer) -> int:
    from backend.taskserver.zenoh_server import ZenohTaskServer
    from backend.zenohnet.session import SessionSpec, ZenohConfigError

    if bool(args.connect) == bool(args.listen):
        raise UsageError(
            "--transport zenoh needs --connect LOCATOR (client) or --listen LOCATOR (peer)"
        )
    spec = SessionSpec(
        mode="client" if args.connect else "peer",
        connect=tuple(args.connect),
        listen=tuple(args.listen),
        config_file=args.zenoh_config,
    )
    name = server.config.server.name
    try:
        zserver = ZenohTaskServer(server, spec)
    except ValueError as err:
        raise UsageError(f"[server] name: {err}") from None

    try:
        _serve_until_signalled(server, lambda ready, stop: zserver.serve(ready=ready, stop=stop))
    except (ConnectionError, ZenohConfigError) as err:
        raise UsageError(f"rtm task-server {name}: {err}") from None
    return 0


Serve = Callable[[Callable[[str], None], asyncio.Event], Awaitable[None]]
"""Runs a transport until ``stop`` is set, calling ``ready(address)`` once it listens."""


def _serve_until_signalled(server: TaskServer, serve: Serve) -> None:
    """Run ``serve`` until SIGTERM or SIGINT, the ROS 2 actions prepared first.

    The ready line ``rtm task-server NAME listening on ADDRESS`` is what
    whoever started the server waits for.
    """

    async def main() -> None:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGTERM, signal.SIGINT):
            loop.add_signal_handler(sig, stop.set)

        def ready(where: str) -> None:
            print(f"rtm task-server {server.config.server.name} listening on {where}", flush=True)

        await _prepare_ros2(server)
        await serve(ready, stop)

    asyncio.run(main())


def _off_loopback(args: argparse.Namespace) -> str | None:
    """The flag that makes the server reachable from other machines, if any."""
    if args.transport != "zenoh":
        return None if is_loopback_host(args.host) else f"--host {args.host}"
    for flag, locators in (("--listen", args.listen), ("--connect", args.connect)):
        for locator in locators or ():
            # tcp/HOST:PORT, udp/[::1]:PORT, ...
            address = locator.split("/", 1)[-1].rsplit(":", 1)[0].strip("[]")
            if not is_loopback_host(address):
                return f"{flag} {locator}"
    return None


async def _prepare_ros2(server: TaskServer) -> None:
    """Connect the ROS 2 actions before serving (imports Zenoh only when there are some)."""
    actions = [a for a in server.config.action if a.kind != "command"]
    if actions:
        await server._ros2().prepare(actions, server.log)

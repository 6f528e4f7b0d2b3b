"""``rtm task-server``: run a PN Task Server (paper IV.B) as its own process.

Prints ``rtm task-server NAME listening on ws://HOST:PORT`` once ready. The
shared token comes from ``[server] token`` in the task description, else
from the environment variable RTM_TASK_SERVER_TOKEN, else it is generated
and printed once (``token: ...``). Binds 127.0.0.1 unless told otherwise.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import secrets
import signal

from backend.commands._common import UsageError
from backend.taskserver.config import ConfigError, load_config
from backend.taskserver.server import TaskServer

TOKEN_ENV = "RTM_TASK_SERVER_TOKEN"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("task-server", help="run a PN Task Server for the executor")
    p.add_argument("--config", required=True, metavar="TASKS.toml", help="task description file")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8765, help="port (0: any free port)")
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
    server = TaskServer(config, token)

    async def main() -> None:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGTERM, signal.SIGINT):
            loop.add_signal_handler(sig, stop.set)

        def ready(url: str) -> None:
            print(f"rtm task-server {config.server.name} listening on {url}", flush=True)

        await server.serve(args.host, args.port, ready=ready, stop=stop)

    try:
        asyncio.run(main())
    except OSError as err:
        raise UsageError(
            f"cannot listen on {args.host}:{args.port}: {err.strerror or err}"
        ) from None
    return 0

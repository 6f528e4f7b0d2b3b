"""``rtm serve [--host 127.0.0.1] [--port 8000] [--data DIR]``: the service.

One process holds the nets, the analysis engine and the executor; on first
start it creates its data directory, loads nets/examples and starts the
local processes of its local-process file (--local, default
nets/examples/local.toml: the simulated Puma driver and its task server;
--no-robot / --no-task-servers skip them; docs/service.md). Settings come from flags,
the environment (RTM_HOST, RTM_PORT, RTM_DATA, ...) or a TOML config file
(--config or RTM_CONFIG); the effective settings are printed at start.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import secrets
import socket
import sys

from backend.commands._common import UsageError, add_zenoh_config_option
from backend.petri.errors import NetError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="run the rtm service (REST + websocket API and the editor)")
    p.add_argument("--host", default=None, help="address to bind (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=None, help="port (default 8000)")
    p.add_argument("--data", default=None, help="data directory (default ./data)")
    p.add_argument("--config", default=None, help="a TOML settings file")
    p.add_argument(
        "--api-token",
        default=None,
        help="token required for changes and websockets; off loopback for every request "
        "(at least 32 characters; generated and printed once when absent off loopback)",
    )
    p.add_argument("--locations", default=None, help="location file of the primitive actions")
    p.add_argument(
        "--local",
        default=None,
        metavar="LOCAL.toml",
        help="local processes to start with the service (default nets/examples/local.toml)",
    )
    p.add_argument(
        "--no-task-servers", action="store_true", help="do not start the local task servers"
    )
    p.add_argument(
        "--no-robot",
        action="store_true",
        help="do not start the simulated Puma and its viser scene",
    )
    p.add_argument(
        "--viser-port", type=int, default=None, help="port of the viser 3D scene (default 8080)"
    )
    p.add_argument(
        "--robot-realtime-factor",
        type=float,
        default=None,
        metavar="X",
        help="simulated seconds per wall second of the simulated Puma "
        "(default 1: paced to the clock; 0: as fast as it can, for repeated learning runs)",
    )
    p.add_argument(
        "--robot-seed",
        type=int,
        default=None,
        metavar="N",
        help="seed of the simulated Puma's camera noise and object poses (default 0)",
    )
    p.add_argument(
        "--ros2-domain",
        type=int,
        default=None,
        metavar="D",
        help="publish runs on ROS 2 topics /rtm/records and /rtm/marking (rmw_zenoh format) "
        "in domain D; needs --zenoh-connect",
    )
    p.add_argument(
        "--zenoh-connect",
        default=None,
        metavar="LOCATOR",
        help="Zenoh router of the ROS 2 system, e.g. tcp/127.0.0.1:7447",
    )
    p.add_argument(
        "--ros2-style",
        choices=("rmw_zenoh", "bridge"),
        default=None,
        help="ROS 2 keys: rmw_zenoh (default; Rolling/Kilted) or bridge "
        "(zenoh-bridge-ros2dds, for DDS-based Humble/Jazzy)",
    )
    add_zenoh_config_option(p, "the session of --zenoh-connect")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import uvicorn

    from backend.api.app import create_app
    from backend.services import load_settings

    if args.robot_realtime_factor is not None:
        factor = args.robot_realtime_factor
        if not (math.isfinite(factor) and factor >= 0):
            raise UsageError(f"--robot-realtime-factor: must be a number >= 0, got {factor}")
        # The driver is a child process: it reads its default pace from the
        # environment it inherits (robot_sim.driver.REALTIME_FACTOR_ENV).
        os.environ["RTM_PUMA_REALTIME_FACTOR"] = repr(factor)
    if args.robot_seed is not None:
        if args.robot_seed < 0:
            raise UsageError(f"--robot-seed: must be >= 0, got {args.robot_seed}")
        os.environ["RTM_PUMA_SEED"] = str(args.robot_seed)
    try:
        settings = load_settings(
            config=args.config,
            host=args.host,
            port=args.port,
            data=args.data,
            api_token=args.api_token,
            locations=args.locations,
            local_processes=args.local,
            start_task_servers=False if args.no_task_servers else None,
            start_robot=False if args.no_robot else None,
            viser_port=args.viser_port,
            ros2_domain=args.ros2_domain,
            zenoh_connect=args.zenoh_connect,
            zenoh_config=args.zenoh_config,
            ros2_style=args.ros2_style,
        )
        # Refuse bad files here, with a message, before the server starts.
        if settings.locations is not None:
            from backend.executor import load_locations

            load_locations(settings.locations)
        if settings.local_processes is not None:
            from backend.services.processes import load_local

            if settings.local_processes.is_file():
                load_local(settings.local_processes)
            elif args.local is not None:
                raise NetError(str(settings.local_processes), "no such local-process file")
    except NetError as err:
        raise UsageError(str(err)) from None
    generated = not settings.loopback and not settings.api_token
    if generated:
        # as Jupyter does: a strong token, printed once, never stored
        settings.api_token = secrets.token_urlsafe(32)
    print("rtm serve settings: " + json.dumps(settings.public(), sort_keys=True), flush=True)
    # Bind first, so a busy port is a clear refusal (exit 2) before anything
    # is created, and "listening on" is printed only once it is true.
    sock = _listen(settings.host, settings.port)
    app = create_app(settings)
    url = f"http://{settings.host}:{sock.getsockname()[1]}/"
    print(f"rtm serve: listening on {url}", flush=True)
    if generated:
        print(
            f"rtm serve: off loopback every request needs the API token; generated for this "
            f"start (shown only now): {settings.api_token}\n  open {url}?token={settings.api_token}",
            flush=True,
        )
    # No permessage-deflate: on loopback and LAN, compressing every record
    # message for every client costs more CPU than the bytes it saves.
    config = uvicorn.Config(
        app,
        host=settings.host,
        port=settings.port,
        log_level="warning",
        lifespan="on",
        ws_per_message_deflate=False,
        # The run websocket writes live records below ASGI on this protocol
        # (backend/api/ws_frames.py); named, so that "auto" choosing another
        # one in some uvicorn release cannot quietly send them through ASGI.
        ws="websockets-sansio",
        # A stop must not wait forever on open connections (a monitor tab, a
        # websocket client): after 5 s they are closed and shutdown proceeds.
        timeout_graceful_shutdown=5,
    )
    server = uvicorn.Server(config)
    from backend.commands.serve_announce import announce_in_background

    announce_in_background(url, settings.api_token, robot=settings.start_robot)
    server.run(sockets=[sock])
    sys.stdout.flush()
    # uvicorn.run exits 3 when the application fails to start; keep that.
    return 0 if server.started else 3


def _listen(host: str, port: int) -> socket.socket:
    """A listening TCP socket on host:port, or UsageError naming the address.

    The socket is made with ``proto=IPPROTO_TCP`` on purpose: asyncio sets
    ``TCP_NODELAY`` only on accepted sockets whose ``proto`` says TCP, and
    ``socket.create_server`` leaves it 0. Without it a response written in
    two segments (headers, then body) meets the client's delayed ACK under
    Nagle's algorithm and every request after the first on a kept-alive
    connection waits ~40 ms. ``TCP_NODELAY`` on the listener as well, since
    Linux copies it to accepted sockets.
    """
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM, socket.IPPROTO_TCP)
    try:
        if os.name == "posix":
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if family == socket.AF_INET6:
            sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 1)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.bind((host, port))
        sock.listen(2048)
    except OSError as err:
        sock.close()
        raise UsageError(
            f"--port {port}: cannot listen on {host}:{port}: {err.strerror or err}"
        ) from None
    return sock

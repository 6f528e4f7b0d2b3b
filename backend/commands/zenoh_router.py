"""``rtm zenoh-router --listen LOCATOR``: a Zenoh router in Python.

It stands in for ``zenohd`` or rmw_zenoh's ``rmw_zenohd`` where neither is
installed: task servers and executors in client mode connect to it and it
routes between them. ``--zenoh-config`` adds a Zenoh configuration file
(TLS, mTLS, access control). Prints ``rtm zenoh-router listening on
LOCATOR`` once ready; stops on SIGTERM or SIGINT.
"""

from __future__ import annotations

import argparse
import signal
import threading

from backend.commands._common import UsageError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("zenoh-router", help="run a Zenoh router (stands in for zenohd)")
    p.add_argument(
        "--listen",
        action="append",
        required=True,
        metavar="LOCATOR",
        help="endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable)",
    )
    p.add_argument(
        "--zenoh-config", default=None, metavar="FILE.json5", help="a Zenoh configuration file"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from backend.zenohnet.session import SessionSpec, ZenohConfigError, open_session

    spec = SessionSpec(mode="router", listen=tuple(args.listen), config_file=args.zenoh_config)
    try:
        session = open_session(spec)
    except (ConnectionError, ZenohConfigError) as err:
        raise UsageError(str(err)) from None
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    print(f"rtm zenoh-router listening on {', '.join(args.listen)}", flush=True)
    stop.wait()
    session.close()
    return 0

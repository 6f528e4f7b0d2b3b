"""Round trip of a no-op primitive action over Zenoh beside websocket v1, same run.

``python bench/bench_zenoh.py [--rounds N]`` starts, on loopback, a Python
Zenoh router (``rtm zenoh-router``), one task server over Zenoh in client
mode through it, one in peer mode, and one over websocket v1, each hosting
``noop`` (``argv = ["true"]``). The executor's clients then run N
sequential requests (submit -> finished at the client) on each, in
interleaved blocks so the machine's load hits all three alike, and N bare
protocol round trips (a cancel of an unknown id -> ack). Prints p50/p99 per
transport and the ratio to websocket v1, with the load average.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from _task_servers import NOOP, DoneListener, Request, pct, protocol_round_trips, task_server  # noqa: E402  (beside this file)

from backend import launch  # noqa: E402
from backend.taskserver import protocol as M  # noqa: E402
from backend.taskserver.client import TaskServerClient  # noqa: E402
from backend.taskserver.zenoh_client import ZenohTaskServerClient  # noqa: E402
from backend.zenohnet.session import SessionSpec  # noqa: E402

TOKEN = "bench-token-0123456789"


async def block(client: TaskServerClient, lst: DoneListener, tag: str, n: int) -> tuple[list, list]:
    action_ms, proto_ms = [], []
    for i in range(n):
        rid = f"{tag}:{i}"
        t0 = time.perf_counter()
        await client.submit(Request(rid))
        action_ms.append((await lst.wait(rid) - t0) * 1e3)
    for i in range(n):
        t0 = time.perf_counter()
        await client._send(M.Cancel(id=f"{tag}:none:{i}"))
        if isinstance(client, ZenohTaskServerClient):
            proto_ms.append((time.perf_counter() - t0) * 1e3)  # the query waited for the ack
        else:
            proto_ms.append(float("nan"))  # websocket: measured by bench_executor.py
    return action_ms, proto_ms


async def measure(urls: dict[str, str], router: str, peer: str, rounds: int, blocks: int):
    clients: dict[str, tuple[TaskServerClient, DoneListener]] = {}
    for name, client in (
        ("websocket v1", TaskServerClient("ws", urls["ws"], TOKEN)),
        (
            "zenoh client mode (router)",
            ZenohTaskServerClient("zc", SessionSpec(connect=(router,)), TOKEN),
        ),
        ("zenoh peer mode", ZenohTaskServerClient("zp", SessionSpec(connect=(peer,)), TOKEN)),
    ):
        lst = DoneListener(expect_success=True)
        await client.start(lst)
        clients[name] = (client, lst)
    action = {name: [] for name in clients}
    proto = {name: [] for name in clients}
    per = max(rounds // blocks, 1)
    for b in range(blocks):  # interleaved: load hits every transport alike
        for name, (client, lst) in clients.items():
            a, p = await block(client, lst, f"{name[:2]}{b}", per)
            action[name] += a
            proto[name] += p
    proto["websocket v1"] = await protocol_round_trips(urls["ws"], TOKEN, rounds)
    for client, _ in clients.values():
        await client.close()
    return action, proto


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rounds", type=int, default=400)
    parser.add_argument("--blocks", type=int, default=8)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp, contextlib.ExitStack() as procs:
        router = f"tcp/127.0.0.1:{launch.free_port()}"
        peer = f"tcp/127.0.0.1:{launch.free_port()}"
        zenohd = procs.enter_context(
            launch.Launched(launch.rtm("zenoh-router", "--listen", router), name="zenoh router")
        )
        zenohd.wait_line(" listening on ", 60)
        urls = {}
        for name, flags in (
            ("ws", ["--port", "0"]),
            ("zc", ["--transport", "zenoh", "--connect", router]),
            ("zp", ["--transport", "zenoh", "--listen", peer]),
        ):
            server = procs.enter_context(task_server(Path(tmp), name, TOKEN, NOOP, flags))
            urls[name] = server.url
        load_before = os.getloadavg()[0]
        action, proto = asyncio.run(measure(urls, router, peer, args.rounds, args.blocks))
        load_after = os.getloadavg()[0]
    print(
        f"# no-op action round trip, {args.rounds} sequential per transport "
        f"(interleaved in {args.blocks} blocks); load average {load_before:.1f} -> {load_after:.1f}"
    )
    ws50 = pct(action["websocket v1"], 50)
    print("| transport | action p50 | action p99 | ratio p50 to ws | protocol p50 | protocol p99 |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name in action:
        a, p = action[name], proto[name]
        print(
            f"| {name} | {pct(a, 50):.2f} ms | {pct(a, 99):.2f} ms | {pct(a, 50) / ws50:.2f}x "
            f"| {pct(p, 50):.2f} ms | {pct(p, 99):.2f} ms |"
        )


if __name__ == "__main__":
    main()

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
import os
import selectors
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from backend.taskserver import protocol as M  # noqa: E402
from backend.taskserver.client import TaskServerClient  # noqa: E402
from backend.taskserver.zenoh_client import ZenohTaskServerClient  # noqa: E402
from backend.zenohnet.session import SessionSpec  # noqa: E402

TOKEN = "bench-token-0123456789"
NOOP = '[[action]]\nname = "noop"\nargv = ["true"]\n'


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(argv: list[str]) -> tuple[subprocess.Popen[str], str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "backend.cli", *argv],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)  # type: ignore[arg-type]
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if sel.select(0.5):
            line = proc.stdout.readline()  # type: ignore[union-attr]
            if " listening on " in line:
                return proc, line.split(" listening on ")[1].strip()
    proc.kill()
    raise RuntimeError(f"{argv[0]} did not start")


class Listener:
    def __init__(self) -> None:
        self.done: dict[str, float] = {}
        self.event = asyncio.Event()

    def action_started(self, rid: str) -> None:
        pass

    def action_event(self, rid: str, event: str) -> None:
        pass

    def action_finished(self, rid, status, duration_s=None, cost=None, message=None) -> None:
        assert status == "success", (rid, status, message)
        self.done[rid] = time.perf_counter()
        self.event.set()


async def block(client: TaskServerClient, lst: Listener, tag: str, n: int) -> tuple[list, list]:
    action_ms, proto_ms = [], []
    for i in range(n):
        rid = f"{tag}:{i}"
        t0 = time.perf_counter()
        await client.submit(
            SimpleNamespace(request_id=rid, task="", action="noop", server="s", parameters={})
        )
        while rid not in lst.done:
            lst.event.clear()
            await lst.event.wait()
        action_ms.append((lst.done[rid] - t0) * 1e3)
    for i in range(n):
        t0 = time.perf_counter()
        await client._send(M.Cancel(id=f"{tag}:none:{i}"))
        if isinstance(client, ZenohTaskServerClient):
            proto_ms.append((time.perf_counter() - t0) * 1e3)  # the query waited for the ack
        else:
            proto_ms.append(float("nan"))  # websocket: measured by bench_executor.py
    return action_ms, proto_ms


async def ws_protocol(url: str, n: int) -> list[float]:
    from websockets.asyncio.client import connect

    out = []
    async with connect(url) as ws:
        await ws.send(M.encode(M.Hello(version=1, token=TOKEN)))
        await ws.recv()
        for i in range(n):
            t0 = time.perf_counter()
            await ws.send(M.encode(M.Cancel(id=f"none:{i}")))
            while not isinstance(M.parse_message(await ws.recv()), M.Ack):
                pass
            out.append((time.perf_counter() - t0) * 1e3)
    return out


def pct(values: list[float], q: int) -> float:
    return statistics.quantiles(values, n=100, method="inclusive")[q - 1]


async def measure(urls: dict[str, str], router: str, peer: str, rounds: int, blocks: int):
    clients: dict[str, tuple[TaskServerClient, Listener]] = {}
    for name, client in (
        ("websocket v1", TaskServerClient("ws", urls["ws"], TOKEN)),
        (
            "zenoh client mode (router)",
            ZenohTaskServerClient("zc", SessionSpec(connect=(router,)), TOKEN),
        ),
        ("zenoh peer mode", ZenohTaskServerClient("zp", SessionSpec(connect=(peer,)), TOKEN)),
    ):
        lst = Listener()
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
    proto["websocket v1"] = await ws_protocol(urls["ws"], rounds)
    for client, _ in clients.values():
        await client.close()
    return action, proto


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rounds", type=int, default=400)
    parser.add_argument("--blocks", type=int, default=8)
    args = parser.parse_args()
    procs: list[subprocess.Popen[str]] = []
    with tempfile.TemporaryDirectory() as tmp:
        try:
            router = f"tcp/127.0.0.1:{free_port()}"
            peer = f"tcp/127.0.0.1:{free_port()}"
            proc, _ = start(["zenoh-router", "--listen", router])
            procs.append(proc)
            urls = {}
            for name, flags in (
                ("ws", ["--port", "0"]),
                ("zc", ["--transport", "zenoh", "--connect", router]),
                ("zp", ["--transport", "zenoh", "--listen", peer]),
            ):
                cfg = Path(tmp) / f"{name}.toml"
                cfg.write_text(f'[server]\nname = "{name}"\ntoken = "{TOKEN}"\n\n{NOOP}')
                proc, url = start(["task-server", "--config", str(cfg), *flags])
                procs.append(proc)
                urls[name] = url
            load_before = os.getloadavg()[0]
            action, proto = asyncio.run(measure(urls, router, peer, args.rounds, args.blocks))
            load_after = os.getloadavg()[0]
        finally:
            for proc in procs:
                proc.kill()
                proc.wait(10)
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

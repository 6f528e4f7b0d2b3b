"""Benchmark: the service's run websocket and its responsiveness.

Run from the repository root::

    python bench/bench_service.py            # 50 clients, 10 s of run
    python bench/bench_service.py --quick    # 10 clients, 4 s
    python bench/bench_service.py --client sansio   # diagnostic clients (below)

A real ``rtm serve`` process (uvicorn, no local processes) is started on a
fresh data directory; the bench is its client, in this process.

1. **Fan-out latency.** One run of a net with ``--loops`` independent
   cycles ``idle -> t_go -> work -> t_done -> idle`` whose primitive task is a
   simulated action of ``--duration`` seconds, paced to about 200
   firings/s. ``--clients`` websocket clients follow it. Latency of a record
   = the client's CLOCK_MONOTONIC at receipt - (the run's monotonic origin +
   the record's ``t``); the clock is the machine's, shared by the processes.
   Reported: firings/s achieved, p50/p99/max latency over every record at
   every client, and drops (records a client missed or got twice: must be 0).
   Target p99 < 50 ms, with the default clients (websockets' asyncio
   client); ``--client sansio`` stamps frames as their bytes arrive, a
   diagnostic of how much of the tail is the clients' own CPU.
2. **A light GET during a heavy analysis.** A qualitative analysis job of a
   net of ``--cycles`` independent two-place cycles (2^cycles markings) runs
   in its job process while the bench times ``GET /api/runs/{id}`` 400
   times, 5 ms apart. Reported: p50/p99 with and without the job. Target
   p99 < 50 ms.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx
from websockets.asyncio.client import connect

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

import _service  # noqa: E402  (beside this file)
from _nets import path_arcs  # noqa: E402


def loop_net(loops: int, duration: float) -> dict[str, Any]:
    places, transitions, arcs = [], [], []
    tasks = []
    for k in range(loops):
        places += [
            {"id": f"idle{k}", "initial_tokens": 1},
            {"id": f"work{k}", "role": "primitive_task"},
        ]
        transitions += [{"id": f"go{k}"}, {"id": f"done{k}"}]
        arcs += path_arcs(f"idle{k}", f"go{k}", f"work{k}", f"done{k}", f"idle{k}")
        tasks.append(
            {"place": f"work{k}", "actions": [{"name": f"tick{k}", "mean_duration_s": duration}]}
        )
    return {
        "name": f"{loops} paced loops",
        "net": {"places": places, "transitions": transitions, "arcs": arcs},
        "interpretation": {"primitive_tasks": tasks},
    }


def cycles_net(n: int) -> dict[str, Any]:
    places, transitions, arcs = [], [], []
    for k in range(n):
        places += [{"id": f"a{k}", "initial_tokens": 1}, {"id": f"b{k}"}]
        transitions += [{"id": f"f{k}"}, {"id": f"g{k}"}]
        arcs += path_arcs(f"a{k}", f"f{k}", f"b{k}", f"g{k}", f"a{k}")
    return {
        "name": f"{n} cycles",
        "net": {"places": places, "transitions": transitions, "arcs": arcs},
    }


def pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))]


async def follow(url: str, times: list[tuple[float, float]], seqs: list[int]) -> None:
    """One client: (receipt monotonic, record t) for every record, until the end.

    A frame is stamped on receipt and parsed only after the run: the 50
    clients share the machine's 2 cores with the service, and parsing every
    frame as it comes (a fifth of a client process's time) took CPU from the
    service under test, so the bench measured its own clients' contention.
    The receipt stamp is taken before any parsing either way."""
    frames: list[tuple[float, str | bytes]] = []
    async with connect(url, max_queue=None) as ws:
        await ws.recv()  # snapshot
        async for frame in ws:
            now = time.monotonic()
            frames.append((now, frame))
            # the last record; confirmed by parsing the frame
            if '"run_finished"' in frame and _last(json.loads(frame)):  # type: ignore[operator]
                break
    _collect(frames, times, seqs)


async def follow_sansio(url: str, times: list[tuple[float, float]], seqs: list[int]) -> None:
    """The same client on an asyncio ``Protocol`` with websockets' sans-I/O
    parser (``--client sansio``): every frame parsed as it arrives and
    stamped when its bytes do, without the asyncio client's queue and task
    switch per frame. A diagnostic: beside the default client in the same
    minutes it shows how much of the tail is the clients' own CPU."""
    from websockets.client import ClientProtocol
    from websockets.frames import Frame, Opcode
    from websockets.uri import parse_uri

    loop = asyncio.get_running_loop()
    done: asyncio.Future[None] = loop.create_future()
    frames: list[tuple[float, str | bytes]] = []
    wsuri = parse_uri(url)
    ws = ClientProtocol(wsuri, max_size=None)

    class Reader(asyncio.Protocol):
        def connection_made(self, transport: asyncio.BaseTransport) -> None:
            self.transport: Any = transport
            ws.send_request(ws.connect())
            self.transport.write(b"".join(ws.data_to_send()))

        def data_received(self, data: bytes) -> None:
            now = time.monotonic()
            ws.receive_data(data)
            for event in ws.events_received():
                if isinstance(event, Frame) and event.opcode is Opcode.TEXT:
                    frames.append((now, bytes(event.data)))
                    last = b'"run_finished"' in event.data and _last(json.loads(event.data))
                    if last and not done.done():
                        done.set_result(None)
            if out := ws.data_to_send():  # pongs, the close reply
                self.transport.write(b"".join(out))

        def connection_lost(self, exc: Exception | None) -> None:
            if not done.done():
                done.set_exception(ConnectionError(f"{url}: connection lost ({exc})"))

    transport, _ = await loop.create_connection(Reader, wsuri.host, wsuri.port)
    try:
        await done
    finally:
        transport.close()
    _collect(frames[1:], times, seqs)  # frames[0] is the snapshot


def _collect(
    frames: list[tuple[float, str | bytes]], times: list[tuple[float, float]], seqs: list[int]
) -> None:
    """(receipt, record t) and the seq of every record in the frames."""
    for now, frame in frames:
        msg = json.loads(frame)
        if msg["type"] == "record":
            batch = [msg["record"]]
        elif msg["type"] == "records":
            batch = msg["records"]
        else:
            continue
        for rec in batch:
            seqs.append(rec["seq"])
            times.append((now, rec["t"]))


def _last(msg: dict[str, Any]) -> bool:
    """Whether a message carries the run's last record."""
    if msg["type"] == "record":
        return bool(msg["record"]["type"] == "run_finished")
    if msg["type"] == "records":
        return bool(msg["records"][-1]["type"] == "run_finished")
    return False


def client_process(url: str, n: int, barrier: Any, out: Any, client: str = "websockets") -> None:
    """n clients in one process (the bench spreads clients over processes so
    that the clients' own JSON parsing is not what is measured)."""
    follower = follow_sansio if client == "sansio" else follow

    async def main() -> list[tuple[list[tuple[float, float]], list[int]]]:
        results = [([], []) for _ in range(n)]
        tasks = []
        for times, seqs in results:
            tasks.append(asyncio.create_task(follower(url, times, seqs)))
        await asyncio.sleep(0.5 + 0.02 * n)  # connected and snapshot read
        await asyncio.get_running_loop().run_in_executor(None, barrier.wait)
        await asyncio.wait_for(asyncio.gather(*tasks), 300)
        return results  # type: ignore[return-value]

    out.put(asyncio.run(main()))


async def fanout(
    base: str,
    clients: int,
    seconds: float,
    loops: int,
    duration: float,
    procs: int,
    batch: int = 0,
    client: str = "websockets",
) -> dict[str, Any]:
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    async with httpx.AsyncClient(base_url=base, timeout=30) as api:
        net = (await api.post("/api/nets", json=loop_net(loops, duration))).json()["id"]
        body = {"net_id": net, "backend": "simulated", "max_firings": 10_000_000, "policy": "first"}
        run = (await api.post("/api/runs", json=body)).json()["id"]
        ws_url = base.replace("http", "ws") + f"/ws/runs/{run}?after=0&batch={batch}"
        barrier = ctx.Barrier(procs + 1)
        out = ctx.Queue()
        shares = [clients // procs + (1 if i < clients % procs else 0) for i in range(procs)]
        workers = [
            ctx.Process(target=client_process, args=(ws_url, k, barrier, out, client))
            for k in shares
        ]
        for w in workers:
            w.start()
        await asyncio.get_running_loop().run_in_executor(None, barrier.wait)
        view = (await api.post(f"/api/runs/{run}/start")).json()
        origin = view["t_origin_monotonic"]
        t0 = time.monotonic()
        await asyncio.sleep(seconds)
        await api.post(f"/api/runs/{run}/stop", json={"reason": "bench"})
        elapsed = time.monotonic() - t0
        results = []
        for _ in workers:
            results += await asyncio.get_running_loop().run_in_executor(None, out.get)
        for w in workers:
            w.join(30)
        records = []
        after = 0
        while page := (
            await api.get(f"/api/runs/{run}/records", params={"after": after, "limit": 10000})
        ).json():
            records += page
            after = page[-1]["seq"]
    stored = [r["seq"] for r in records]
    fired = sum(1 for r in records if r["type"] == "fired")
    drops = sum(1 for _, seqs in results if seqs != stored)
    lat = [now - (origin + t) for times, _ in results for now, t in times]
    return {
        "clients": clients,
        "client_processes": procs,
        "client": client,
        "batch": batch,
        "records": len(stored),
        "firings_per_s": fired / elapsed,
        "records_per_s": len(stored) / elapsed,
        "messages": len(lat),
        "p50_ms": 1000 * pct(lat, 0.5),
        "p99_ms": 1000 * pct(lat, 0.99),
        "max_ms": 1000 * max(lat),
        "clients_with_gaps_or_duplicates": drops,
    }


def time_gets(base: str, path: str, n: int) -> list[float]:
    out = []
    with httpx.Client(base_url=base, timeout=30) as api:
        for _ in range(n):
            t = time.perf_counter()
            r = api.get(path)
            out.append(time.perf_counter() - t)
            assert r.status_code == 200
            time.sleep(0.005)
    return out


def light_get(base: str, cycles: int, n: int) -> dict[str, Any]:
    with httpx.Client(base_url=base, timeout=30) as api:
        small = api.post("/api/nets", json=loop_net(1, 0.1)).json()["id"]
        run = api.post("/api/runs", json={"net_id": small, "backend": "simulated"}).json()["id"]
        path = f"/api/runs/{run}"
        idle = time_gets(base, path, n)
        big = api.post("/api/nets", json=cycles_net(cycles)).json()["id"]
        job = api.post(
            f"/api/nets/{big}/jobs",
            json={"kind": "qualitative", "params": {"max_states": 5_000_000}},
        ).json()
        while api.get(f"/api/jobs/{job['job_id']}").json()["state"] == "queued":
            time.sleep(0.05)
        time.sleep(1.0)  # let the child process get into the search
        busy = time_gets(base, path, n)
        state = api.get(f"/api/jobs/{job['job_id']}").json()["state"]
        api.delete(f"/api/jobs/{job['job_id']}")
    return {
        "idle_p50_ms": 1000 * pct(idle, 0.5),
        "idle_p99_ms": 1000 * pct(idle, 0.99),
        "busy_p50_ms": 1000 * pct(busy, 0.5),
        "busy_p99_ms": 1000 * pct(busy, 0.99),
        "job_state_after": state,
        "markings": 2**cycles,
    }


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--clients", type=int, default=None)
    ap.add_argument("--seconds", type=float, default=None)
    ap.add_argument("--loops", type=int, default=10)
    ap.add_argument("--duration", type=float, default=0.09, help="simulated action seconds")
    ap.add_argument("--cycles", type=int, default=20, help="two-place cycles of the heavy net")
    ap.add_argument("--procs", type=int, default=2, help="processes the clients are spread over")
    ap.add_argument("--batch", type=int, default=0, help="clients ask ?batch=N (records messages)")
    ap.add_argument(
        "--client",
        choices=["websockets", "sansio"],
        default="websockets",
        help="the asyncio websockets client (the figure), or a sans-I/O one stamping on arrival",
    )
    args = ap.parse_args()
    clients = args.clients or (10 if args.quick else 50)
    seconds = args.seconds or (4.0 if args.quick else 10.0)
    with tempfile.TemporaryDirectory() as tmp, _service.serve(Path(tmp)) as svc:
        base = svc.url
        fan = asyncio.run(
            fanout(
                base,
                clients,
                seconds,
                args.loops,
                args.duration,
                args.procs,
                args.batch,
                args.client,
            )
        )
        print(
            f"1. fan-out: {clients} websocket clients in {args.procs} processes, "
            f"{fan['firings_per_s']:.0f} firings/s "
            f"({fan['records_per_s']:.0f} records/s, {fan['records']} records, {fan['messages']} deliveries)"
        )
        print(
            f"   record -> client latency p50 {fan['p50_ms']:.1f} ms, p99 {fan['p99_ms']:.1f} ms, max {fan['max_ms']:.1f} ms; "
            f"clients with gaps or duplicates: {fan['clients_with_gaps_or_duplicates']} "
            f"(target p99 < 50 ms: {'met' if fan['p99_ms'] < 50 else 'MISSED'})"
        )
        get = light_get(base, args.cycles, 100 if args.quick else 400)
        print(
            f"2. GET /api/runs/{{id}}: idle p50 {get['idle_p50_ms']:.1f} ms p99 {get['idle_p99_ms']:.1f} ms; "
            f"during a qualitative job on {get['markings']} markings p50 {get['busy_p50_ms']:.1f} ms "
            f"p99 {get['busy_p99_ms']:.1f} ms (job {get['job_state_after']}; target p99 < 50 ms: "
            f"{'met' if get['busy_p99_ms'] < 50 else 'MISSED'})"
        )
        print(json.dumps({"fanout": fan, "light_get": get}))
    return 0


if __name__ == "__main__":
    sys.exit(main())

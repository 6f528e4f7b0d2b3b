"""Latency guard: the service's and the task server's latency targets, briefly.

Run from the repository root before a change to the HTTP server, the
websocket hub or the task server lands (docs/execution.md, "Latency
guard")::

    python bench/check_latency.py            # ~30 s
    python bench/check_latency.py --rounds 400 --seconds 8

Each figure is measured beside a baseline in the same run, so a loaded
machine moves both:

=================================  ==========================  =====================================
figure                             target                      same-run baseline
=================================  ==========================  =====================================
kept-alive ``GET /api/health``     p50 < 5 ms and <= 1.5x the  the same request with
(one ``httpx.Client``)             baseline + 1 ms             ``Connection: close``
websocket fan-out, 50 clients at   p99 < 50 ms                 one client on the same run rate
~200 firings/s, record -> client
no-op action round trip (``true``  p50 < 5 ms and <= 3x the    bare ``create_subprocess_exec("true")``
through a loopback task server)    baseline + 1 ms             in this process
=================================  ==========================  =====================================

The ratio bounds catch what an absolute target hides on a fast machine: the
~40 ms Nagle/delayed-ACK stall of a kept-alive connection, or a spawn that
forks the whole server. A table is printed; the exit status is 1 when any
target is missed (2 for bad arguments). It is a benchmark, not a test: the
suite asserts no wall-clock times. Note the machine's load (``uptime``)
beside the figures and re-run when it is high.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import httpx

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(HERE))

import _service  # noqa: E402  (beside this file)
import bench_executor  # noqa: E402
import bench_service  # noqa: E402
from _task_servers import NOOP, task_server  # noqa: E402


@dataclass
class Row:
    figure: str
    value_ms: float
    target: str
    baseline: str
    baseline_ms: float
    met: bool


def bounded_row(figure: str, value: float, factor: float, baseline: str, base_ms: float) -> Row:
    """A row whose target is < 5 ms and at most ``factor`` x the same-run
    baseline + 1 ms (the ratio catches a stall a fast machine would hide)."""
    return Row(
        figure,
        value,
        f"< 5 ms, <= {factor:g}x baseline + 1 ms",
        baseline,
        base_ms,
        value < 5 and value <= factor * base_ms + 1,
    )


def http_rows(base: str, rounds: int) -> list[Row]:
    """Kept-alive requests against ``Connection: close`` ones, interleaved."""
    kept: list[float] = []
    closed: list[float] = []
    with (
        httpx.Client(base_url=base, timeout=10) as alive,
        httpx.Client(base_url=base, timeout=10) as fresh,
    ):
        alive.get("/api/health")
        for _ in range(rounds):
            t = time.perf_counter()
            alive.get("/api/health")
            kept.append((time.perf_counter() - t) * 1e3)
            t = time.perf_counter()
            fresh.get("/api/health", headers={"Connection": "close"})
            closed.append((time.perf_counter() - t) * 1e3)
    value, base_ms = bench_service.pct(kept, 0.5), bench_service.pct(closed, 0.5)
    return [
        bounded_row("kept-alive GET /api/health p50", value, 1.5, "Connection: close p50", base_ms)
    ]


def fanout_rows(base: str, clients: int, seconds: float) -> list[Row]:
    single = asyncio.run(bench_service.fanout(base, 1, seconds / 2, 10, 0.09, 1))
    many = asyncio.run(bench_service.fanout(base, clients, seconds, 10, 0.09, 2))
    ok = many["p99_ms"] < 50 and many["clients_with_gaps_or_duplicates"] == 0
    return [
        Row(
            f"ws fan-out {clients} clients, {many['firings_per_s']:.0f} firings/s, p99",
            many["p99_ms"],
            "< 50 ms, no gaps",
            "1 client p99",
            single["p99_ms"],
            ok,
        )
    ]


async def bare_spawns(n: int) -> list[float]:
    out = []
    for _ in range(n):
        t = time.perf_counter()
        proc = await asyncio.create_subprocess_exec(
            "true",
            stdin=asyncio.subprocess.DEVNULL,
            stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.PIPE,
            start_new_session=True,
        )
        await proc.communicate()
        out.append((time.perf_counter() - t) * 1e3)
    return out


def action_rows(rounds: int) -> list[Row]:
    with (
        tempfile.TemporaryDirectory() as tmp,
        task_server(Path(tmp), "rt", bench_executor.TOKEN, NOOP) as server,
    ):
        action_ms, _ = asyncio.run(bench_executor.round_trips(server.url, rounds))
    spawn_ms = asyncio.run(bare_spawns(rounds))
    value, base_ms = bench_service.pct(action_ms, 0.5), bench_service.pct(spawn_ms, 0.5)
    return [
        bounded_row("no-op action round trip p50", value, 3, "bare spawn of `true` p50", base_ms)
    ]


def print_table(rows: list[Row]) -> None:
    head = ("figure", "measured", "target", "baseline", "baseline ms", "ratio", "verdict")
    body = [
        (
            r.figure,
            f"{r.value_ms:.2f} ms",
            r.target,
            r.baseline,
            f"{r.baseline_ms:.2f} ms",
            f"{r.value_ms / r.baseline_ms:.2f}x" if r.baseline_ms > 0 else "-",
            "met" if r.met else "MISSED",
        )
        for r in rows
    ]
    widths = [max(len(x[i]) for x in (head, *body)) for i in range(len(head))]
    for line in (head, tuple("-" * w for w in widths), *body):
        print("  ".join(cell.ljust(w) for cell, w in zip(line, widths, strict=True)))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--rounds", type=int, default=200, help="requests / actions per figure")
    ap.add_argument("--clients", type=int, default=50, help="websocket clients of the fan-out")
    ap.add_argument("--seconds", type=float, default=5.0, help="seconds of the fan-out run")
    args = ap.parse_args(argv)
    if args.rounds < 10 or args.clients < 1 or not args.seconds > 0:
        print("check_latency: --rounds >= 10, --clients >= 1, --seconds > 0", file=sys.stderr)
        return 2
    print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
    rows: list[Row] = []
    with (
        tempfile.TemporaryDirectory() as tmp,
        _service.serve(Path(tmp), "--no-task-servers") as svc,
    ):
        rows += http_rows(svc.url, args.rounds)
        rows += fanout_rows(svc.url, args.clients, args.seconds)
    rows += action_rows(args.rounds)
    print_table(rows)
    print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0 if all(r.met for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())

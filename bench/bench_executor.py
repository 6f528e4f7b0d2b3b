"""Benchmark: the PN Executor and the PN Task Servers.

Run from the repository root::

    python bench/bench_executor.py           # full
    python bench/bench_executor.py --quick   # smaller sizes

Printed:

1. Firings per second of the executor on a large net of instant in-process
   actions: a ring of N stages (resource place -> start -> primitive-task
   place -> done -> next stage) with K tokens, every primitive task an
   instant in-process action. Measured for the pure interpreter (the bench
   plays the backend synchronously) and through the asyncio driver with the
   in-process backend; the peer is a name-keyed loop over the reference
   firing rule (backend.petri.semantics.fire + enabled_transitions), run on
   the same ring without interpretation. Target: >= 5,000 firings/s.
2. Round trip of a no-op primitive action (``true``) through a loopback task
   server: submit -> finished, p50 and p99 (target p50 < 5 ms), and the bare
   protocol round trip (cancel of an unknown id -> ack) for comparison.
3. 100 concurrent primitive actions over 4 task servers, driven by the
   executor on a fork/join net: every status must be delivered.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from _nets import path_arcs  # noqa: E402  (beside this file)
from _task_servers import NOOP, DoneListener, Request, pct, protocol_round_trips, task_server  # noqa: E402  (beside this file)

from backend.executor.actions import InProcessBackend, InstantOutcome, RoutingBackend  # noqa: E402
from backend.executor.driver import Driver  # noqa: E402
from backend.executor.interpreter import Dispatch, Interpreter  # noqa: E402
from backend.petri.action_reports import ActionOutcome  # noqa: E402
from backend.petri.document import document_from_dict  # noqa: E402
from backend.petri.marking import Marking  # noqa: E402
from backend.petri.semantics import enabled_transitions, fire  # noqa: E402
from backend.taskserver.client import TaskServerClient  # noqa: E402

TOKEN = "bench-token-123456"


def ring(n: int, k: int, tasks: bool = True):
    places, transitions, arcs, ptasks = [], [], [], []
    for i in range(n):
        places.append({"id": f"r{i}", "initial_tokens": 1 if i % max(n // k, 1) == 0 else 0})
        places.append({"id": f"k{i}", "role": "primitive_task" if tasks else "resource"})
        transitions += [{"id": f"s{i}"}, {"id": f"d{i}"}]
        arcs += path_arcs(f"r{i}", f"s{i}", f"k{i}", f"d{i}", f"r{(i + 1) % n}")
        if tasks:
            ptasks.append({"place": f"k{i}", "actions": [{"name": "noop"}]})
    return document_from_dict(
        {
            "net": {"places": places, "transitions": transitions, "arcs": arcs},
            "interpretation": {"primitive_tasks": ptasks},
        }
    )


def bench_core(n: int, k: int, firings: int) -> tuple[float, float]:
    """(firings per wall second, firings per CPU second)."""
    doc = ring(n, k)
    it = Interpreter(doc, max_firings=firings)
    t0, c0 = time.perf_counter(), time.process_time()
    it.start()
    while it.finished is None:
        for e in it.take_effects():
            if isinstance(e, Dispatch):
                it.action_started(e.request_id)
                it.action_finished(e.request_id, ActionOutcome("success", 0.0))
    return it.firings / (time.perf_counter() - t0), it.firings / (time.process_time() - c0)


def bench_driver(n: int, k: int, firings: int) -> tuple[float, float]:
    doc = ring(n, k)
    it = Interpreter(doc, max_firings=firings)
    backend = InProcessBackend({"noop": lambda r: InstantOutcome()})
    t0, c0 = time.perf_counter(), time.process_time()
    asyncio.run(Driver(it, backend).run())
    return it.firings / (time.perf_counter() - t0), it.firings / (time.process_time() - c0)


def bench_reference(n: int, k: int, firings: int) -> float:
    doc = ring(n, k, tasks=False)
    m = Marking(doc.net.initial_marking())
    t0 = time.perf_counter()
    for _ in range(firings):
        t = enabled_transitions(doc.net, m)[0]
        m = fire(doc.net, m, t)
    return firings / (time.perf_counter() - t0)


async def round_trips(url: str, n: int) -> tuple[list[float], list[float]]:
    lst = DoneListener()
    client = TaskServerClient("s", url, TOKEN)
    await client.start(lst)
    action_ms: list[float] = []
    for i in range(n):
        rid = f"rt:{i}"
        t0 = time.perf_counter()
        await client.submit(Request(rid))
        action_ms.append((await lst.wait(rid) - t0) * 1e3)
    proto_ms = await protocol_round_trips(url, TOKEN, n)
    await client.close()
    return action_ms, proto_ms


def fork_join(n: int):
    places = [{"id": "start", "initial_tokens": 1}, {"id": "done"}]
    arcs = [{"source": "start", "target": "fork"}, {"source": "join", "target": "done"}]
    tasks = []
    for i in range(n):
        places.append({"id": f"a{i}", "role": "primitive_task"})
        arcs += [{"source": "fork", "target": f"a{i}"}, {"source": f"a{i}", "target": "join"}]
        tasks.append({"place": f"a{i}", "actions": [{"name": f"act{i}"}]})
    return document_from_dict(
        {
            "net": {
                "places": places,
                "transitions": [{"id": "fork"}, {"id": "join"}],
                "arcs": arcs,
            },
            "interpretation": {"primitive_tasks": tasks, "goal_marking": {"done": 1}},
        }
    )


async def concurrent(urls: list[str], n: int, sleep_s: float) -> tuple[float, int, str]:
    doc = fork_join(n)
    it = Interpreter(doc, server_for=lambda p, a, d: f"s{int(a[3:]) % len(urls)}")
    clients = {f"s{i}": TaskServerClient(f"s{i}", u, TOKEN) for i, u in enumerate(urls)}
    t0 = time.perf_counter()
    reason = await Driver(it, RoutingBackend(clients)).run(timeout_s=120)
    wall = time.perf_counter() - t0
    del sleep_s
    return wall, it.firings, reason


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    n, k, firings = (200, 20, 20000) if args.quick else (1000, 100, 100000)
    print(f"## 1. firings/s, ring of {n} stages, {k} tokens, {firings} firings")
    core = bench_core(n, k, firings)
    drv = bench_driver(n, k, firings)
    ref = bench_reference(n, k, min(firings, 2000))
    print(
        f"interpreter core (instant actions): {core[0]:8.0f} firings/s wall, {core[1]:8.0f} /s cpu"
    )
    print(
        f"asyncio driver + in-process backend: {drv[0]:8.0f} firings/s wall, {drv[1]:8.0f} /s cpu"
    )
    print(f"reference rule, name-keyed (peer):   {ref:8.0f} firings/s wall")
    print(f"ratio (wall) core/peer: {core[0] / ref:.1f}x   driver/peer: {drv[0] / ref:.1f}x")

    rounds = 100 if args.quick else 400
    with tempfile.TemporaryDirectory() as tmp:
        tmpd = Path(tmp)
        with task_server(tmpd, "rt", TOKEN, NOOP) as server:
            action_ms, proto_ms = asyncio.run(round_trips(server.url, rounds))
        print(f"\n## 2. loopback round trips ({rounds} sequential)")
        print(
            f"no-op action (spawn `true`): p50 {pct(action_ms, 50):.2f} ms  p99 {pct(action_ms, 99):.2f} ms"
        )
        print(
            f"protocol only (cancel->ack): p50 {pct(proto_ms, 50):.2f} ms  p99 {pct(proto_ms, 99):.2f} ms"
        )

        n_act, sleep_s = 100, 1.0
        actions = "".join(
            f'[[action]]\nname = "act{i}"\nargv = ["sleep", "{sleep_s}"]\n\n' for i in range(n_act)
        )
        with contextlib.ExitStack() as servers:
            urls = [
                servers.enter_context(task_server(tmpd, f"s{i}", TOKEN, actions)).url
                for i in range(4)
            ]
            wall, fired, reason = asyncio.run(concurrent(urls, n_act, sleep_s))
        print(f"\n## 3. {n_act} concurrent actions (sleep {sleep_s} s) over 4 task servers")
        print(
            f"run ended: {reason}; firings {fired} (fork + join = 2 means all {n_act} "
            f"statuses delivered); wall {wall:.2f} s vs {n_act * sleep_s:.0f} s sequential"
        )


if __name__ == "__main__":
    main()

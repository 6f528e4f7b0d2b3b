"""What the task-server benchmarks share: a task server started and ready,
a listener that times each request's end, one no-op request.

``bench_executor.py`` and ``bench_zenoh.py`` import it from beside them; the
processes are started by :mod:`backend.launch` (argv lists, a deadline on
every wait, the process group killed at the end).
"""

from __future__ import annotations

import asyncio
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path

from backend import launch
from backend.petri.action_reports import ActionOutcome

NOOP = '[[action]]\nname = "noop"\nargv = ["true"]\n'
"""A task description's ``noop`` action: the command ``true``."""


def task_server(
    tmp: Path, name: str, token: str, actions: str, args: list[str] | None = None
) -> launch.TaskServer:
    """``rtm task-server`` hosting ``actions`` (TOML ``[[action]]`` tables), ready.

    ``args`` replace ``--port 0`` (e.g. the Zenoh options); the server's
    ``url`` is what it printed after ``listening on``.
    """
    cfg = tmp / f"{name}.toml"
    cfg.write_text(f'[server]\nname = "{name}"\ntoken = "{token}"\n\n{actions}')
    return launch.task_server(cfg, args=args)


@dataclass(frozen=True)
class Request:
    """One request of a no-op action (the executor's Dispatch, structurally)."""

    request_id: str
    action: str = "noop"
    task: str = ""
    server: str | None = "s"
    parameters: dict[str, str] = field(default_factory=dict)


class DoneListener:
    """An ActionListener that keeps each request's status and the
    ``time.perf_counter()`` of its end, and wakes :meth:`wait` on each end."""

    def __init__(self, *, expect_success: bool = False) -> None:
        self.expect_success = expect_success
        self.done: dict[str, tuple[str, float]] = {}
        self._ended = asyncio.Event()

    def action_started(self, request_id: str) -> None:
        pass

    def action_event(self, request_id: str, event: str) -> None:
        pass

    def action_finished(self, request_id: str, outcome: ActionOutcome) -> None:
        if self.expect_success:
            assert outcome.status == "success", (request_id, outcome)
        self.done[request_id] = (outcome.status, time.perf_counter())
        self._ended.set()

    async def wait(self, request_id: str) -> float:
        """The ``perf_counter`` time at which ``request_id`` ended, once it has."""
        while request_id not in self.done:
            self._ended.clear()
            await self._ended.wait()
        return self.done[request_id][1]


async def protocol_round_trips(url: str, token: str, n: int) -> list[float]:
    """Milliseconds of ``n`` bare websocket protocol round trips: a cancel of
    an unknown request id, answered by an ack (no process started)."""
    from websockets.asyncio.client import connect

    from backend.taskserver import protocol as M

    out: list[float] = []
    async with connect(url) as ws:
        await ws.send(M.encode(M.Hello(version=M.PROTOCOL_VERSION, token=token)))
        await ws.recv()
        for i in range(n):
            t0 = time.perf_counter()
            await ws.send(M.encode(M.Cancel(id=f"none:{i}")))
            while not isinstance(M.parse_message(await ws.recv()), M.Ack):
                pass
            out.append((time.perf_counter() - t0) * 1e3)
    return out


def pct(values: list[float], q: int) -> float:
    """The q-th percentile (inclusive method)."""
    return statistics.quantiles(values, n=100, method="inclusive")[q - 1]

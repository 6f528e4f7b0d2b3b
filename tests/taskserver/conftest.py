"""Real ``rtm task-server`` processes on loopback for the tests.

Each server is started by :func:`backend.launch.task_server` (``rtm
task-server --port 0``, ready at its "listening on ws://..." line); the
fixture kills every process it started at teardown (SIGKILL, then its group).
"""

from __future__ import annotations

import asyncio
import os
import signal
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from backend import launch
from tests.conftest import TASK_TOKEN, pid_alive, wait_until, write_config

REPO = Path(__file__).resolve().parents[2]
ACT = str(REPO / "nets" / "examples" / "exec" / "actions" / "act.py")
TOKEN = TASK_TOKEN


def act(*args: str) -> list[str]:
    return ["{python}", ACT, *args]


@dataclass
class ServerProc:
    name: str
    proc: launch.TaskServer
    url: str
    port: int | None
    config: Path
    args: tuple[str, ...] | None = None

    def kill(self) -> None:
        """SIGKILL, as a crash (no clean stop)."""
        self.proc.send(signal.SIGKILL)
        self.proc.wait_exit(10)

    def freeze(self) -> None:
        os.kill(self.proc.pid, signal.SIGSTOP)

    def thaw(self) -> None:
        os.kill(self.proc.pid, signal.SIGCONT)


class Servers:
    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.procs: list[ServerProc] = []

    def start(
        self, name: str, actions: list[dict[str, Any]], *, port: int = 0, **kw: Any
    ) -> ServerProc:
        cfg = write_config(self.tmp / f"{name}.toml", name, actions, **kw)
        return self.start_config(name, cfg, port=port)

    def start_config(
        self, name: str, cfg: Path, *, port: int = 0, args: tuple[str, ...] | None = None
    ) -> ServerProc:
        """Start ``rtm task-server``; ``args`` replaces ``--port`` (e.g. Zenoh's flags)."""
        log = self.tmp / f"{name}.{len(self.procs)}.log"
        ts = launch.task_server(cfg, port=port, args=args, log=log, timeout_s=30)
        sp = ServerProc(name, ts, ts.url, ts.port, cfg, args)
        self.procs.append(sp)
        return sp

    def restart(self, server: ServerProc) -> ServerProc:
        server.kill()
        return self.start_config(server.name, server.config, port=server.port, args=server.args)

    def close(self) -> None:
        for sp in self.procs:
            if sp.proc.alive():
                os.kill(sp.proc.pid, signal.SIGCONT)
            sp.proc.send(signal.SIGKILL)
            sp.proc.stop(timeout_s=10)


@pytest.fixture
def servers(tmp_path: Path):
    s = Servers(tmp_path)
    yield s
    s.close()


def grasp_lines(log: Path) -> list[tuple[str, str, int]]:
    """The grasp action's log (act.py ``--log``): request id, what, pid per line."""
    return [(*ln.split()[:2], int(ln.split()[2])) for ln in log.read_text().splitlines()]


def first_grasp_started(log: Path) -> bool:
    return log.exists() and any(" start " in ln for ln in log.read_text().splitlines())


def fired(sink: Any, transition: str) -> bool:
    """Whether the run's records (a ListSink) hold a firing of ``transition``."""
    return any(r.type == "fired" and r.transition == transition for r in sink.records)


def run_beside(driver: Any, act: Callable[[], Awaitable[None]], timeout_s: float = 60) -> str:
    """Run the net to its end while ``act`` (the chaos, the operator) works
    beside it; the run's end reason, once both are done."""

    async def main() -> str:
        task = asyncio.create_task(act())
        reason = await driver.run(timeout_s=timeout_s)
        await task
        return reason

    return asyncio.run(main())


async def at_first_grasp(
    log: Path, sink: Any, hit: Callable[[], object], heal: Callable[[], object]
) -> None:
    """Once the first grasp has started ``hit()`` (kill or freeze its
    server); once the net took its recovery branch (``t_grasp_error``
    fired) ``heal()`` (restart or thaw), both waits bounded."""
    await asyncio.to_thread(wait_until, lambda: first_grasp_started(log))
    hit()
    await asyncio.to_thread(wait_until, lambda: fired(sink, "t_grasp_error"))
    await asyncio.to_thread(heal)


@pytest.fixture(scope="session")
def tools():
    """The helpers above as one fixture (``tools.act``, ``tools.wait_until``, ...)."""
    from types import SimpleNamespace

    helpers = (act, pid_alive, wait_until, write_config)
    return SimpleNamespace(ACT=ACT, TOKEN=TOKEN, REPO=REPO, **{f.__name__: f for f in helpers})


@pytest.fixture(scope="module")
def module_servers(tmp_path_factory):
    s = Servers(tmp_path_factory.mktemp("servers"))
    yield s
    s.close()

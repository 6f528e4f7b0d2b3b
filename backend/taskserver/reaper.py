"""Reaps and ends the orphans a child subreaper adopts.

A task server is a child subreaper (``prctl(PR_SET_CHILD_SUBREAPER)``, see
proc(5) and prctl(2)): when a process below one of its actions loses its
parent, the kernel re-parents it to the server instead of init. Such an
orphan belongs to no action the server still supervises once its request
has ended; this module finds the server's children that are not action
leaders, SIGKILLs those whose request (``RTM_REQUEST_ID`` in their
environment) is no longer running, and reaps the dead ones, so neither
strays nor zombies accumulate.

It never waits for a pid the event loop's child watcher owns: the action
leaders are excluded by pid, and a sweep is skipped while a spawn is in
flight (a new leader is not known by pid until ``create_subprocess_exec``
returns, and reaping it first would make its exit status unknowable).
"""

from __future__ import annotations

import contextlib
import os
import signal
from collections.abc import Iterator


def children() -> set[int]:
    """The pids of this process's children (every thread's, /proc)."""
    found: set[int] = set()
    with contextlib.suppress(OSError):
        for tid in os.listdir("/proc/self/task"):
            with (
                contextlib.suppress(OSError),
                open(f"/proc/self/task/{tid}/children", encoding="ascii") as fh,
            ):
                found.update(int(p) for p in fh.read().split())
    return found


def _state(pid: int) -> str | None:
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            return fh.read().rsplit(b")", 1)[1].split()[0].decode()
    except (OSError, IndexError):
        return None


def _request_id(pid: int) -> str | None:
    try:
        with open(f"/proc/{pid}/environ", "rb") as fh:
            env = fh.read().split(b"\0")
    except OSError:
        return None
    for item in env:
        if item.startswith(b"RTM_REQUEST_ID="):
            return item.split(b"=", 1)[1].decode(errors="replace")
    return None


class OrphanReaper:
    """Owned by the task server; the runner registers leaders and spawns."""

    def __init__(self) -> None:
        self.leaders: set[int] = set()
        self._spawning = 0

    @contextlib.contextmanager
    def spawning(self) -> Iterator[None]:
        """Around a spawn whose pid is not known yet: sweeps wait."""
        self._spawning += 1
        try:
            yield
        finally:
            self._spawning -= 1

    def sweep(self, running: set[str], keep: frozenset[int] = frozenset()) -> list[int]:
        """Kill adopted orphans of ended requests, reap dead ones; the pids reaped.

        Args:
            running: the request ids still running (their orphans are left).
            keep: other children not to touch (the warden).
        """
        if self._spawning:
            return []
        reaped = []
        for pid in children() - self.leaders - keep:
            state = _state(pid)
            if state is None:
                continue
            if state != "Z":
                if _request_id(pid) in running:
                    continue
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.kill(pid, signal.SIGKILL)
                continue  # reaped by a later sweep, once dead
            with contextlib.suppress(ChildProcessError):
                if os.waitpid(pid, os.WNOHANG)[0] == pid:
                    reaped.append(pid)
        return reaped

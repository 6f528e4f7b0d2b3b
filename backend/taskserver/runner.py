"""Runs one primitive action as an operating-system command (paper IV.B).

This is the task level and the Wait Execution (WE) process of Fig. 4: the
command is started with ``create_subprocess_exec`` (an argument list, never
a shell) in its own process group, its stdout is watched for JSON lines that
report events, progress and status while it runs, and its end is turned into
a status. A command that outlives its timeout, or is cancelled, gets SIGTERM
on its whole process group, then SIGKILL after a grace period, so its
children die too; when the command ends, whatever it left in its group is
killed as well. Suspension (SIGSTOP/SIGCONT) stops the timeout clock.

The command is started without a ``preexec_fn`` on purpose: a
``preexec_fn`` forces Python to fork the whole server instead of using
vfork, which costs 5-10 ms per action (a no-op action's round trip went
from ~2 to ~12 ms). That the action dies with its server is the warden's
job instead (:mod:`backend.taskserver.warden`): it watches each group
started here and kills it when the server dies or stops renewing its lease.

JSON lines understood on stdout (other lines are ignored)::

    {"event": "object_seen"}
    {"progress": 0.5, "message": "half way"}
    {"status": "success", "cost": 1.7}
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

from backend.petri.errors import NetError
from backend.petri.limits import loads_json
from backend.taskserver.config import ActionSpec
from backend.taskserver.reaper import OrphanReaper
from backend.taskserver.warden import Warden, kill_tagged

STATUSES = ("success", "failure", "error")


@dataclass(frozen=True)
class RunResult:
    """How one execution ended."""

    status: str  # success | failure | error | cancelled
    duration_s: float
    cost: float | None = None
    exit_code: int | None = None
    message: str | None = None


@dataclass(eq=False)  # one execution: equal only to itself
class ActionRun:
    """One execution of one action; ``run`` returns when the command is gone."""

    spec: ActionSpec
    argv: list[str]
    cwd: str
    env: dict[str, str] = field(repr=False)
    on_event: Callable[[str], None]
    on_progress: Callable[[float | None, str | None], None]
    warden: Warden | None = None
    reaper: OrphanReaper | None = None

    def __post_init__(self) -> None:
        self.proc: asyncio.subprocess.Process | None = None
        self.cancelled = False
        self.suspended = False
        self._changed = asyncio.Event()
        self._status: str | None = None
        self._cost: float | None = None
        self._stderr: deque[str] = deque(maxlen=5)
        self._exited: asyncio.Future[None] | None = None

    async def run(self) -> RunResult:
        t0 = time.monotonic()
        try:
            with self.reaper.spawning() if self.reaper else contextlib.nullcontext():
                self.proc = await asyncio.create_subprocess_exec(
                    *self.argv,
                    cwd=self.cwd,
                    env=self.env,
                    stdin=asyncio.subprocess.DEVNULL,
                    stdout=asyncio.subprocess.PIPE,
                    stderr=asyncio.subprocess.PIPE,
                    start_new_session=True,  # own process group: kill reaches children
                )
                if self.reaper is not None:
                    self.reaper.leaders.add(self.proc.pid)
        except OSError as err:
            return RunResult("error", time.monotonic() - t0, message=f"cannot start: {err}")
        if self.warden is not None:
            self.warden.watch(self.proc.pid, self.spec.kill_grace_s)
        self._exited = self._leader_exit()
        try:
            return await self._supervise(t0)
        finally:
            if self.proc.returncode is None:  # left by an exception: still running
                self._kill_leftovers()
            if self.warden is not None:
                self.warden.forget(self.proc.pid)
            # Reaped by the child watcher once its status is known: no longer ours to skip.
            if self.reaper is not None and self.proc.returncode is not None:
                self.reaper.leaders.discard(self.proc.pid)

    def _leader_exit(self) -> asyncio.Future[None]:
        """Resolves when the command's own process ends.

        ``Process.wait()`` resolves only once the pipes are closed too, which a
        backgrounded child keeps open; a pidfd (Linux) says when the leader
        itself has ended, so its leftovers can be killed at once.
        """
        assert self.proc is not None
        loop = asyncio.get_running_loop()
        try:
            fd = os.pidfd_open(self.proc.pid)
        except ProcessLookupError:  # ended and reaped already
            done: asyncio.Future[None] = loop.create_future()
            done.set_result(None)
            return done
        except (AttributeError, OSError):  # no pidfd here: the pipes decide
            return asyncio.ensure_future(self.proc.wait())  # type: ignore[arg-type]
        fut: asyncio.Future[None] = loop.create_future()

        def readable() -> None:
            loop.remove_reader(fd)
            os.close(fd)
            if not fut.done():
                fut.set_result(None)

        loop.add_reader(fd, readable)
        return fut

    def _kill_leftovers(self) -> None:
        """SIGKILL what the ended command left in its group (a backgrounded
        child). The group id cannot be reused while one of its members lives."""
        assert self.proc is not None
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.proc.pid, signal.SIGKILL)

    async def _supervise(self, t0: float) -> RunResult:
        assert self.proc is not None
        if self.cancelled:  # cancelled while starting
            await self._kill()
        readers = [
            asyncio.create_task(self._read_stdout()),
            asyncio.create_task(self._read_stderr()),
        ]
        timed_out = await self._wait_with_timeout()
        self._kill_leftovers()  # before draining: a leftover holds the pipes open
        duration = time.monotonic() - t0
        # A descendant that left the group (its own session) may still hold
        # the pipes open: after a bounded wait it is found by the request id
        # in its environment and killed too.
        ended = asyncio.ensure_future(self.proc.wait())
        if not (await asyncio.wait({ended}, timeout=1.0))[0]:
            kill_tagged("RTM_REQUEST_ID", self.env.get("RTM_REQUEST_ID", ""))
            if not (await asyncio.wait({ended}, timeout=1.0))[0]:
                ended.cancel()
        _, pending = await asyncio.wait(readers, timeout=0.1)
        for task in pending:
            task.cancel()
        code = self.proc.returncode
        return self._result(code, duration, timed_out)

    async def _wait_with_timeout(self) -> bool:
        assert self.proc is not None and self._exited is not None
        waiter = self._exited
        remaining = self.spec.timeout_s
        while not waiter.done():
            self._changed.clear()
            changed = asyncio.create_task(self._changed.wait())
            start = time.monotonic()
            timeout = None if self.suspended else max(remaining, 0.0)
            await asyncio.wait({waiter, changed}, timeout=timeout, return_when="FIRST_COMPLETED")
            changed.cancel()
            if not self.suspended:
                remaining -= time.monotonic() - start
            if not waiter.done() and remaining <= 0 and not self.suspended:
                await self._kill()
                await waiter
                return True
        return False

    def _result(self, code: int | None, duration: float, timed_out: bool) -> RunResult:
        spec = self.spec
        tail = " | ".join(self._stderr) or None
        if self.cancelled:
            return RunResult("cancelled", duration, self._cost, code, "cancelled")
        if timed_out:
            return RunResult(
                "error", duration, self._cost, code, f"timed out after {spec.timeout_s:g} s"
            )
        if code is not None and code < 0:
            return RunResult("error", duration, self._cost, code, f"killed by signal {-code}")
        status: str | None = None
        if spec.status_from in ("json_lines", "both"):
            status = self._status
        if status is None and spec.status_from in ("exit_code", "both"):
            status = spec.exit_codes.get(code if code is not None else -1)
            if status is None:
                return RunResult(
                    "error",
                    duration,
                    self._cost,
                    code,
                    f"exit code {code} not in exit_codes" + (f"; stderr: {tail}" if tail else ""),
                )
        if status is None:
            return RunResult(
                "error", duration, self._cost, code, "the command reported no status line"
            )
        return RunResult(status, duration, self._cost, code, tail if status != "success" else None)

    async def _read_stdout(self) -> None:
        assert self.proc is not None and self.proc.stdout is not None
        # Events and progress are always read; the status only when the
        # action's status comes from JSON lines.
        watch_status = self.spec.status_from in ("json_lines", "both")
        async for raw in self.proc.stdout:
            try:  # bounded: an action may echo what it read (depth, digits)
                obj = loads_json(raw, "output line")
            except NetError:
                continue
            if not isinstance(obj, dict):
                continue
            if isinstance(obj.get("event"), str):
                self.on_event(obj["event"])
            if "progress" in obj or "message" in obj:
                frac = obj.get("progress")
                msg = obj.get("message")
                self.on_progress(
                    float(frac) if isinstance(frac, int | float) else None,
                    msg if isinstance(msg, str) else None,
                )
            if watch_status and obj.get("status") in STATUSES:
                self._status = obj["status"]
            cost = obj.get("cost")
            if isinstance(cost, int | float) and not isinstance(cost, bool) and cost >= 0:
                self._cost = float(cost)

    async def _read_stderr(self) -> None:
        assert self.proc is not None and self.proc.stderr is not None
        async for raw in self.proc.stderr:
            line = raw.decode(errors="replace").strip()
            if line:
                self._stderr.append(line[:300])

    def _signal(self, sig: int) -> None:
        if self.proc is None or self.proc.returncode is not None:
            return
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.proc.pid, sig)

    async def _kill(self) -> None:
        """SIGTERM to the group, SIGKILL after the grace period."""
        if self.proc is None or self.proc.returncode is not None:
            return
        self._signal(signal.SIGTERM)
        self._signal(signal.SIGCONT)  # a stopped process cannot handle SIGTERM
        assert self._exited is not None
        try:
            await asyncio.wait_for(asyncio.shield(self._exited), self.spec.kill_grace_s)
        except TimeoutError:
            self._signal(signal.SIGKILL)
        # Children that ignored SIGTERM die with the group.
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.proc.pid, signal.SIGKILL)

    async def cancel(self) -> None:
        self.cancelled = True
        self._changed.set()
        await self._kill()

    def suspend(self) -> bool:
        if not self.spec.suspendable or self.proc is None or self.proc.returncode is not None:
            return False
        self._signal(signal.SIGSTOP)
        self.suspended = True
        self._changed.set()
        return True

    def resume(self) -> bool:
        if not self.suspended:
            return False
        self._signal(signal.SIGCONT)
        self.suspended = False
        self._changed.set()
        return True

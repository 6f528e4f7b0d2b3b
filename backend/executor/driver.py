"""The asyncio driver around the pure interpreter.

It carries out the interpreter's effects on an
:class:`~backend.executor.actions.ActionBackend` (dispatch, cancel,
suspend, resume), feeds the backend's reports back (it is the backend's
:class:`~backend.executor.actions.ActionListener`), and exposes operator
control to code running in the same event loop (the service, tests).
A request that cannot be delivered because its task server is unreachable
ends at once with status ``error``, so the net takes its recovery branch.
"""

from __future__ import annotations

import asyncio
import contextlib
import time

from backend.executor.actions import ActionBackend
from backend.executor.interpreter import Cancel, Dispatch, Interpreter, Resume, Suspend


class Driver:
    """Runs one :class:`Interpreter` against one backend until the run ends."""

    def __init__(self, interpreter: Interpreter, backend: ActionBackend) -> None:
        self.interp = interpreter
        self.backend = backend
        self._wake = asyncio.Event()
        self.started = asyncio.Event()

    # ------------------------------------------------------- ActionListener
    def action_started(self, request_id: str) -> None:
        self.interp.action_started(request_id)
        self._wake.set()

    def action_event(self, request_id: str, event: str) -> None:
        self.interp.action_event(request_id, event)
        self._wake.set()

    def action_finished(
        self,
        request_id: str,
        status: str,
        duration_s: float | None = None,
        cost: float | None = None,
        message: str | None = None,
    ) -> None:
        self.interp.action_finished(request_id, status, duration_s, cost, message)
        self._wake.set()

    # ------------------------------------------------------------- the loop
    async def connect(self) -> None:
        """Start the backend (connect to task servers); raises ConnectionError."""
        await self.backend.start(self)

    async def run(self, *, timeout_s: float | None = None, connect: bool = True) -> str:
        """Run until the interpreter finishes; return the finish reason.

        Args:
            timeout_s: stop the run (reason ``stopped``) after that long.
            connect: call :meth:`connect` first (skip when already done).
        """
        if connect:
            await self.connect()
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        try:
            self.interp.start()
            self.started.set()
            while True:
                await self._drain()
                if self.interp.finished is not None:
                    break
                self._wake.clear()
                if deadline is None:
                    await self._wake.wait()
                    continue
                remaining = deadline - time.monotonic()
                try:
                    await asyncio.wait_for(self._wake.wait(), max(remaining, 0.0))
                except TimeoutError:
                    self.interp.stop(who="driver", why=f"timeout after {timeout_s} s")
            await self._drain()
        finally:
            await self.backend.close()
        assert self.interp.finished is not None
        return self.interp.finished

    async def _drain(self) -> None:
        while True:
            effects = self.interp.take_effects()
            if not effects:
                return
            for effect in effects:
                if isinstance(effect, Dispatch):
                    try:
                        await self.backend.submit(effect)
                    except ConnectionError as err:
                        self.interp.action_finished(
                            effect.request_id, "error", None, None, f"not delivered: {err}"
                        )
                elif isinstance(effect, Cancel):
                    await self._quiet(self.backend.cancel(effect.request_id))
                elif isinstance(effect, Suspend):
                    await self._quiet(self.backend.suspend(effect.request_id))
                elif isinstance(effect, Resume):
                    await self._quiet(self.backend.resume(effect.request_id))

    @staticmethod
    async def _quiet(coro: object) -> None:
        # A cancel to a lost server: the server cancels orphaned actions itself.
        with contextlib.suppress(ConnectionError):
            await coro  # type: ignore[misc]

    # ------------------------------------------------------ operator control
    def insert_tokens(
        self, place: str, n: int = 1, *, who: str, why: str, force: bool = False
    ) -> None:
        self.interp.insert_tokens(place, n, who=who, why=why, force=force)
        self._wake.set()

    def remove_tokens(
        self, place: str, n: int = 1, *, who: str, why: str, force: bool = False
    ) -> None:
        self.interp.remove_tokens(place, n, who=who, why=why, force=force)
        self._wake.set()

    def step(self, *, who: str, why: str = "step") -> None:
        self.interp.step(who=who, why=why)
        self._wake.set()

    def pause(self, *, who: str, why: str, suspend: bool = False) -> None:
        self.interp.pause(who=who, why=why, suspend=suspend)
        self._wake.set()

    def resume(self, *, who: str, why: str) -> None:
        self.interp.resume(who=who, why=why)
        self._wake.set()

    def stop(self, *, who: str, why: str) -> None:
        self.interp.stop(who=who, why=why)
        self._wake.set()

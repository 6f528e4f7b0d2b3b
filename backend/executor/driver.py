"""The asyncio driver around the pure interpreter.

It carries out the interpreter's effects on an
:class:`~backend.executor.actions.ActionBackend` (dispatch, cancel,
suspend, resume), feeds the backend's reports back (it is the backend's
:class:`~backend.executor.actions.ActionListener`), and exposes operator
control to code running in the same event loop (the service, tests).
A request that cannot be delivered because its task server is unreachable
ends at once with status ``error``, so the net takes its recovery branch.

Fencing: when a backend reports a running request *fenced* (its task server
was lost while it ran, ``action_fenced``), the driver dispatches nothing to
that server, nor to a primitive-task place whose start consumes a resource
place the fenced request may hold, until the fence is cleared: by the
server's confirmation that the request is gone (``fence_cleared``) or by an
operator (:meth:`Driver.clear_fence`). Held dispatches keep their order and
go out when nothing fences them any more; each fence and each clearing is a
record (docs/execution.md, "Fencing").
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from dataclasses import dataclass

from backend.executor.actions import ActionBackend
from backend.executor.interpreter import Cancel, Dispatch, Interpreter, Resume, Suspend
from backend.petri.action_reports import ActionOutcome
from backend.petri.net import ArcKind, PlaceRole


@dataclass(frozen=True)
class Fence:
    """A fenced request: where it ran and what it may hold."""

    request_id: str
    server: str | None
    place: str | None
    resources: frozenset[str]


class Driver:
    """Runs one :class:`Interpreter` against one backend until the run ends."""

    def __init__(
        self,
        interpreter: Interpreter,
        backend: ActionBackend,
        *,
        clear_fences_after_s: float | None = None,
    ) -> None:
        """Args:
        interpreter: the run.
        backend: where actions run.
        clear_fences_after_s: lift a fence the server has not confirmed
            after that long, on the operator's behalf given in advance
            (``rtm run --clear-fences-after``); None waits for the server.
        """
        self.clear_fences_after_s = clear_fences_after_s
        self.interp = interpreter
        self.backend = backend
        self._wake = asyncio.Event()
        self.started = asyncio.Event()
        self.fences: dict[str, Fence] = {}
        self._held: list[Dispatch] = []
        self._ready: list[Dispatch] = []
        self._sent: dict[str, Dispatch] = {}
        self._resources: dict[str, frozenset[str]] = {}

    # ------------------------------------------------------- ActionListener
    def action_started(self, request_id: str) -> None:
        self.interp.action_started(request_id)
        self._wake.set()

    def action_event(self, request_id: str, event: str) -> None:
        self.interp.action_event(request_id, event)
        self._wake.set()

    def action_finished(self, request_id: str, outcome: ActionOutcome) -> None:
        self.interp.action_finished(request_id, outcome)
        self._wake.set()

    def action_fenced(self, request_id: str, server: str | None, message: str) -> None:
        sent = self._sent.get(request_id)
        place = sent.task if sent is not None else None
        held = self._resources_of(place) if place else frozenset()
        self.fences[request_id] = Fence(request_id, server, place, held)
        self.interp.note_fence(request_id, server=server, resources=sorted(held), message=message)
        if self.clear_fences_after_s is not None:
            asyncio.get_running_loop().call_later(
                self.clear_fences_after_s, self._clear_unconfirmed, request_id
            )
        self._wake.set()

    def _clear_unconfirmed(self, request_id: str) -> None:
        if request_id in self.fences:
            after = self.clear_fences_after_s
            why = f"not confirmed by its server within {after:g} s (--clear-fences-after)"
            self.clear_fence(request_id, who="operator", why=why)

    def fence_cleared(self, request_id: str, server: str | None, how: str) -> None:
        if self.fences.pop(request_id, None) is None:
            return
        self.interp.note_fence_cleared(request_id, server=server, who="task server", why=how)
        self._release()

    def clear_fence(self, request_id: str | None = None, *, who: str, why: str) -> list[str]:
        """Lift one fence (or every one): the operator vouches the action is gone.

        Returns the request ids cleared; the backend stops asking its server.
        """
        ids = [request_id] if request_id is not None else sorted(self.fences)
        cleared = []
        for rid in ids:
            fence = self.fences.pop(rid, None)
            if fence is None:
                continue
            forget = getattr(self.backend, "clear_fence", None)
            if forget is not None:
                forget(rid)
            self.interp.note_fence_cleared(rid, server=fence.server, who=who, why=why)
            cleared.append(rid)
        self._release()
        return cleared

    @property
    def held(self) -> list[str]:
        """Request ids the interpreter dispatched that a fence holds back."""
        return [d.request_id for d in self._held]

    def _resources_of(self, place: str) -> frozenset[str]:
        """Resource places consumed by the transitions that start ``place``:
        what a request of that primitive task may hold while it runs."""
        found = self._resources.get(place)
        if found is None:
            net = self.interp.doc.net
            resources = {p.id for p in net.places if p.role is PlaceRole.RESOURCE}
            starts = {a.source for a in net.arcs if a.target == place}
            found = frozenset(
                a.source
                for a in net.arcs
                if a.target in starts and a.source in resources and a.kind is not ArcKind.INHIBITOR
            )
            self._resources[place] = found
        return found

    def _fenced(self, effect: Dispatch) -> bool:
        if not self.fences:
            return False
        needs = self._resources_of(effect.task)
        return any(
            (f.server is not None and f.server == effect.server) or (f.resources & needs)
            for f in self.fences.values()
        )

    def _release(self) -> None:
        """Move held dispatches nothing fences any more to the send queue, in order."""
        still = []
        for effect in self._held:
            (still if self._fenced(effect) else self._ready).append(effect)
        self._held = still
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

    async def _submit(self, effect: Dispatch) -> None:
        self._sent[effect.request_id] = effect
        try:
            await self.backend.submit(effect)
        except ConnectionError as err:
            self.interp.action_finished(
                effect.request_id, ActionOutcome("error", message=f"not delivered: {err}")
            )

    async def _drain(self) -> None:
        while True:
            ready, self._ready = self._ready, []
            for effect in ready:
                await self._submit(effect)
            effects = self.interp.take_effects()
            if not effects and not self._ready:
                return
            for effect in effects:
                if isinstance(effect, Dispatch):
                    if self._fenced(effect):
                        self._held.append(effect)  # sent once its fence is cleared
                    else:
                        await self._submit(effect)
                elif isinstance(effect, Cancel):
                    if any(h.request_id == effect.request_id for h in self._held):
                        self._held = [h for h in self._held if h.request_id != effect.request_id]
                        continue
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

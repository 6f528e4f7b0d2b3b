"""How the driver talks to whatever runs primitive actions.

The interpreter emits :class:`~backend.executor.interpreter.Dispatch`
effects; an :class:`ActionBackend` carries them out and reports back through
an :class:`~backend.petri.action_reports.ActionListener`. Both are
structural protocols over plain types (the request and the listener are
defined in :mod:`backend.petri.action_reports`), so the websocket client of
the task servers (:mod:`backend.taskserver.client`) implements them without
importing the executor. Unreachable servers raise :class:`ConnectionError` (or a
subclass) from ``start`` or ``submit``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

from backend.petri.action_reports import ActionListener, ActionOutcome, ActionRequest


class ActionBackend(Protocol):
    """Runs primitive actions somewhere (in process, on task servers)."""

    async def start(self, listener: ActionListener) -> None: ...

    async def submit(self, request: ActionRequest) -> None: ...

    async def cancel(self, request_id: str) -> None: ...

    async def suspend(self, request_id: str) -> bool: ...

    async def resume(self, request_id: str) -> bool: ...

    async def close(self) -> None: ...


@dataclass(frozen=True)
class InstantOutcome:
    """What an in-process action reports: events, then its status."""

    status: str = "success"
    events: Sequence[str] = ()
    cost: float | None = None


Handler = Callable[[ActionRequest], InstantOutcome]


class InProcessBackend:
    """Runs registered Python callables instantly, inside the event loop.

    Handlers are registered explicitly by action name (never imported from a
    string); an action without a handler finishes with status error.
    """

    def __init__(self, handlers: Mapping[str, Handler] | None = None) -> None:
        self.handlers = dict(handlers or {})
        self._listener: ActionListener | None = None
        self.submitted: list[str] = []

    async def start(self, listener: ActionListener) -> None:
        self._listener = listener

    async def submit(self, request: ActionRequest) -> None:
        listener = self._listener
        assert listener is not None, "start() first"
        self.submitted.append(request.request_id)
        handler = self.handlers.get(request.action)
        listener.action_started(request.request_id)
        if handler is None:
            missing = f"no in-process handler for {request.action}"
            listener.action_finished(
                request.request_id, ActionOutcome("error", duration_s=0.0, message=missing)
            )
            return
        outcome = handler(request)
        for event in outcome.events:
            listener.action_event(request.request_id, event)
        listener.action_finished(
            request.request_id,
            ActionOutcome(outcome.status, duration_s=0.0, cost=outcome.cost),
        )

    async def cancel(self, request_id: str) -> None:
        return None

    async def suspend(self, request_id: str) -> bool:
        return False

    async def resume(self, request_id: str) -> bool:
        return False

    async def close(self) -> None:
        return None


class RoutingBackend:
    """Sends each request to the backend of its task server (the location map)."""

    def __init__(self, backends: Mapping[str, ActionBackend]) -> None:
        self.backends = dict(backends)
        self._owner: dict[str, str] = {}

    async def start(self, listener: ActionListener) -> None:
        for backend in self.backends.values():
            await backend.start(listener)

    def _for(self, server: str | None) -> ActionBackend:
        if server is None or server not in self.backends:
            raise ConnectionError(f"no task server named {server!r} in the location file")
        return self.backends[server]

    async def submit(self, request: ActionRequest) -> None:
        backend = self._for(request.server)
        self._owner[request.request_id] = request.server or ""
        await backend.submit(request)

    async def cancel(self, request_id: str) -> None:
        server = self._owner.get(request_id)
        if server in self.backends:
            await self.backends[server].cancel(request_id)

    async def suspend(self, request_id: str) -> bool:
        server = self._owner.get(request_id)
        return server in self.backends and await self.backends[server].suspend(request_id)

    async def resume(self, request_id: str) -> bool:
        server = self._owner.get(request_id)
        return server in self.backends and await self.backends[server].resume(request_id)

    def clear_fence(self, request_id: str) -> None:
        """Tell the request's backend to stop waiting for its server's word."""
        forget = getattr(self.backends.get(self._owner.get(request_id, "")), "clear_fence", None)
        if forget is not None:
            forget(request_id)

    async def close(self) -> None:
        for backend in self.backends.values():
            await backend.close()

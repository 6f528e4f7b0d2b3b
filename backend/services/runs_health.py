"""Health of the task servers of the location map, for ``GET /api/servers``.

One probe connection per server (the protocol's ``hello``, then heartbeats
both ways, docs/taskserver-protocol.md): ``connected`` is whether the
session is open, ``last_heartbeat`` the wall-clock time of the last frame
received. A lost server is retried every ``retry_s``. The probe runs no
actions; the server treats it as an executor session without requests.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel, Field
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed, InvalidHandshake, InvalidURI

from backend.executor import LocationMap, ServerAddress
from backend.petri.action_reports import ActionOutcome
from backend.taskserver import PROTOCOL_VERSION, ProtocolError, encode, parse_message
from backend.taskserver.protocol import Heartbeat, Hello, Welcome


class ServerStatus(BaseModel):
    """A task server of the location map as its probe sees it."""

    name: str
    url: str
    connected: bool
    last_heartbeat: float | None = None
    problem: str | None = Field(default=None, description="why it is not connected now")
    actions: list[str] = Field(default_factory=list, description="the actions it hosts")
    protocol_version: int | None = None
    connected_since: float | None = None
    reconnects: int = Field(default=0, description="probe sessions after the first")
    last_error: str | None = None
    last_error_at: float | None = None


@dataclass
class ServerHealth:
    name: str
    url: str
    connected: bool = False
    last_heartbeat: float | None = None
    problem: str | None = None
    actions: tuple[str, ...] = ()
    protocol_version: int | None = None
    server: str | None = None  # the name the server gives itself in welcome
    sessions: int = 0  # probe sessions opened; more than one: it came back (a restart)
    connected_since: float | None = None
    last_error: str | None = None  # kept after the server is back, with its time
    last_error_at: float | None = None

    def fail(self, problem: str) -> None:
        self.problem = problem
        self.last_error, self.last_error_at = problem, time.time()

    @property
    def reconnects(self) -> int:
        """Probe sessions after the first: the server restarted or was lost."""
        return max(0, self.sessions - 1)

    def public(self) -> ServerStatus:
        return ServerStatus.model_validate(self, from_attributes=True)


class _NoRequests:
    """The probe's listener: it sends no requests, so nothing is reported."""

    def action_started(self, request_id: str) -> None:
        return None

    def action_event(self, request_id: str, event: str) -> None:
        return None

    def action_finished(self, request_id: str, outcome: ActionOutcome) -> None:
        return None


class HealthMonitor:
    """Keeps one probe per server of ``locations()`` (re-read every ``retry_s``)."""

    def __init__(self, locations: Callable[[], LocationMap], retry_s: float = 1.0) -> None:
        self.locations = locations
        self.retry_s = retry_s
        self.health: dict[str, ServerHealth] = {}
        self._probes: dict[str, asyncio.Task[None]] = {}
        self._main: asyncio.Task[None] | None = None

    def start(self) -> None:
        self._main = asyncio.create_task(self._watch())

    async def _watch(self) -> None:
        while True:
            servers = self.locations().servers
            for name, addr in servers.items():
                h = self.health.get(name)
                if h is None or h.url != addr.url:
                    if name in self._probes:
                        self._probes.pop(name).cancel()
                    self.health[name] = ServerHealth(name, addr.url)
                    self._probes[name] = asyncio.create_task(self._probe(addr))
            for name in list(self.health):
                if name not in servers:
                    self.health.pop(name)
                    if name in self._probes:
                        self._probes.pop(name).cancel()
            await asyncio.sleep(self.retry_s)

    async def _probe(self, addr: ServerAddress) -> None:
        h = self.health[addr.name]
        if addr.transport == "zenoh":
            await self._probe_zenoh(addr, h)
            return
        while True:
            try:
                async with connect(addr.url, open_timeout=2.0, ping_interval=None) as ws:
                    await ws.send(encode(Hello(version=PROTOCOL_VERSION, token=addr.token)))
                    reply = parse_message(await asyncio.wait_for(ws.recv(), 2.0))
                    if not isinstance(reply, Welcome):
                        h.connected = False
                        h.fail(f"refused: {getattr(reply, 'message', reply)}")
                    else:
                        h.connected, h.problem = True, None
                        h.last_heartbeat = h.connected_since = time.time()
                        h.actions = tuple(a.name for a in reply.actions)
                        h.protocol_version, h.server = reply.version, reply.server
                        h.sessions += 1
                        await self._session(ws, h, reply)
            except (OSError, TimeoutError, InvalidHandshake, InvalidURI, ProtocolError) as err:
                h.fail(f"cannot connect: {err}")
            except ConnectionClosed as err:
                h.fail(f"connection closed ({err})")
            h.connected = False
            h.connected_since = None
            await asyncio.sleep(self.retry_s)

    async def _probe_zenoh(self, addr: ServerAddress, h: ServerHealth) -> None:
        """The same health over Zenoh: the executor's own client, with no requests,
        mirrored every 0.2 s (liveliness and heartbeats decide ``connected``)."""
        from backend.taskserver import TaskServerUnreachable
        from backend.taskserver.transports import client_of

        while True:
            client: Any = client_of(addr.name, addr, connect_timeout_s=2.0)
            try:
                await client.start(_NoRequests())
            except TaskServerUnreachable as err:
                h.fail(err.problem)
                await asyncio.sleep(self.retry_s)
                continue
            seen = 0
            try:
                while True:
                    if client.connected.is_set():
                        reply = client.welcome
                        if client.connections != seen:
                            seen = client.connections
                            h.sessions += 1
                            h.connected_since = time.time()
                        h.connected, h.problem = True, None
                        h.last_heartbeat = time.time() - client.silent_s
                        h.actions = tuple(a.name for a in reply.actions)
                        h.protocol_version, h.server = reply.version, reply.server
                    elif h.connected:
                        h.connected, h.connected_since = False, None
                        h.fail(client.last_problem or "lost")
                    await asyncio.sleep(0.2)
            finally:
                await client.close()

    async def _session(self, ws: Any, h: ServerHealth, welcome: Welcome) -> None:
        async def beat() -> None:
            while True:
                await asyncio.sleep(welcome.heartbeat_s)
                await ws.send(encode(Heartbeat()))

        beater = asyncio.create_task(beat())
        try:
            while True:
                await asyncio.wait_for(ws.recv(), welcome.dead_after_s)
                h.last_heartbeat = time.time()
        except TimeoutError:
            h.fail(f"no heartbeat for {welcome.dead_after_s:g} s")
        finally:
            beater.cancel()

    def public(self) -> list[ServerStatus]:
        known = self.locations().servers
        out = []
        for name, addr in sorted(known.items()):
            h = self.health.get(name) or ServerHealth(name, addr.url, problem="not probed yet")
            out.append(h.public())
        return out

    async def stop(self) -> None:
        tasks = [t for t in (self._main, *self._probes.values()) if t is not None]
        for t in tasks:
            t.cancel()
        for t in tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await t

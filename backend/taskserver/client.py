"""The executor's websocket client of one PN Task Server.

It implements the executor's ``ActionBackend`` protocol structurally (it
imports nothing from the executor; requests and listeners are the protocols
of :mod:`backend.petri.action_reports`): ``start(listener)``, ``submit``,
``cancel``, ``suspend``, ``resume``, ``close``; reports go to the listener's
``action_started`` / ``action_event`` / ``action_finished``.

Faults: the server sends a heartbeat every ``heartbeat_s``; a connection
silent for ``dead_after_s`` (or closed) is lost, and every request in flight
on it ends at once with status ``error`` so the net takes its recovery
branch. The client then reconnects with a capped back-off; on reconnecting it
cancels the requests it had given up (in case the server was only cut off)
and never re-sends them, so nothing is executed twice.

Fencing: a request lost that way is *fenced*. The listener hears
``action_fenced`` at once, but the request's ``error`` comes only when the
server's warden guarantees the action is gone: ``heartbeat_s + lease_s +
kill_grace_s`` after the last message from the server (the lease and the
grace are announced in ``welcome``; a server without a warden announces no
lease and the error comes at once). So the net's recovery never overlaps
the abandoned action. The fence itself lifts only when the server confirms
the request is gone (a ``cancel`` answered "already finished" or "unknown
request" after reconnecting; asked again every heartbeat while it is still
being cancelled): the listener hears ``fence_cleared``.
"""

from __future__ import annotations

import asyncio
import contextlib
import sys
import time
from collections.abc import Callable
from dataclasses import KW_ONLY, dataclass, field
from typing import TypedDict

from pydantic import BaseModel
from websockets.asyncio.client import ClientConnection, connect
from websockets.exceptions import ConnectionClosed, InvalidHandshake, InvalidURI

from backend.petri.action_reports import ActionListener, ActionOutcome, ActionRequest
from backend.taskserver import protocol as M

# Beyond the warden's bound: its /proc poll and the loop's scheduling.
FENCE_SLACK_S = 0.25


class TaskServerUnreachable(ConnectionError):
    """The task server cannot be reached or refused the connection."""

    def __init__(self, name: str, url: str, problem: str) -> None:
        self.name = name
        self.url = url
        self.problem = problem
        super().__init__(f"task server {name!r} at {url}: {problem}")


class ClientOptions(TypedDict, total=False):
    """How a client connects and reconnects (the keyword options of
    :class:`TaskServerClient`, passed on by the other transports' clients)."""

    connect_timeout_s: float
    reconnect: bool
    reconnect_delay_s: float
    reconnect_max_delay_s: float
    client_name: str


@dataclass(eq=False)  # a connection: equal only to itself, hashable by identity
class TaskServerClient:
    """One connection (re-established when lost) to one task server.

    The fields are its address and :class:`ClientOptions`; the rest is the
    connection's state, set up by ``__post_init__``.
    """

    name: str
    url: str
    token: str = field(repr=False)
    _: KW_ONLY
    connect_timeout_s: float = 3.0
    reconnect: bool = True
    reconnect_delay_s: float = 0.1
    reconnect_max_delay_s: float = 2.0
    client_name: str = "rtm-executor"

    def __post_init__(self) -> None:
        self.welcome: M.Welcome | None = None
        self._ws: ClientConnection | None = None
        self._listener: ActionListener | None = None
        self._inflight: dict[str, ActionRequest] = {}
        self._given_up: set[str] = set()
        self._supervisor: asyncio.Task[None] | None = None
        self._beat: asyncio.Task[None] | None = None
        self._closing = False
        self.connected = asyncio.Event()
        self.connections = 0
        self.losses = 0
        # request id -> action name, until the server confirms it is gone
        self.fenced: dict[str, str] = {}
        self._last_heard = 0.0  # time.monotonic() of the last message
        self._timers: set[asyncio.TimerHandle] = set()

    # ------------------------------------------------------------ connect
    async def _open(self) -> ClientConnection:
        try:
            ws = await connect(
                self.url,
                open_timeout=self.connect_timeout_s,
                ping_interval=None,
                max_size=1 << 20,
            )
        except (OSError, TimeoutError, InvalidHandshake, InvalidURI) as err:
            raise TaskServerUnreachable(self.name, self.url, f"cannot connect ({err})") from None
        try:
            await ws.send(
                M.encode(
                    M.Hello(version=M.PROTOCOL_VERSION, token=self.token, client=self.client_name)
                )
            )
            reply = M.parse_message(await asyncio.wait_for(ws.recv(), self.connect_timeout_s))
        except (TimeoutError, ConnectionClosed, M.ProtocolError) as err:
            await ws.close()
            raise TaskServerUnreachable(self.name, self.url, f"no welcome ({err})") from None
        if isinstance(reply, M.Error):
            await ws.close()
            raise TaskServerUnreachable(
                self.name, self.url, f"refused the connection: {reply.code}: {reply.message}"
            )
        if not isinstance(reply, M.Welcome):
            await ws.close()
            raise TaskServerUnreachable(self.name, self.url, f"unexpected {reply.type}")  # type: ignore[attr-defined]
        self.welcome = reply
        self.connections += 1
        return ws

    async def start(self, listener: ActionListener) -> None:
        """Connect once (raise :class:`TaskServerUnreachable`), then supervise."""
        self._listener = listener
        ws = await self._open()
        await self._attach(ws)
        self._supervisor = asyncio.create_task(self._supervise())

    async def _attach(self, ws: ClientConnection) -> None:
        self._ws = ws
        self.connected.set()
        if self._beat is not None:
            self._beat.cancel()
        self._beat = asyncio.create_task(self._heartbeat(ws))
        self._last_heard = time.monotonic()
        # Requests given up on a lost connection may still run if the server
        # was only cut off: cancel them, never re-send them. The answers
        # confirm fenced requests gone.
        for rid in sorted(self._given_up | set(self.fenced)):
            await self._send(M.Cancel(id=rid))
        self._given_up.clear()

    async def _heartbeat(self, ws: ClientConnection) -> None:
        assert self.welcome is not None
        with contextlib.suppress(ConnectionClosed):
            while True:
                await asyncio.sleep(self.welcome.heartbeat_s)
                await ws.send(M.encode(M.Heartbeat()))

    async def _supervise(self) -> None:
        delay = self.reconnect_delay_s
        while not self._closing:
            ws = self._ws
            assert ws is not None and self.welcome is not None
            reason = await self._read(ws, self.welcome.dead_after_s)
            self.connected.clear()
            self._ws = None
            if self._beat is not None:
                self._beat.cancel()
            ws.transport.abort() if ws.transport is not None else None
            if self._closing:
                return
            self.losses += 1
            self._fail_inflight(f"task server {self.name!r} at {self.url} lost: {reason}")
            if not self.reconnect:
                return
            while not self._closing:
                await asyncio.sleep(delay)
                try:
                    new = await self._open()
                except TaskServerUnreachable:
                    delay = min(delay * 2, self.reconnect_max_delay_s)
                    continue
                delay = self.reconnect_delay_s
                await self._attach(new)
                break

    async def _read(self, ws: ClientConnection, dead_after_s: float) -> str:
        while True:
            try:
                frame = await asyncio.wait_for(ws.recv(), dead_after_s)
            except TimeoutError:
                return f"no heartbeat for {dead_after_s:g} s"
            except ConnectionClosed as err:
                return f"connection closed ({err.rcvd.code if err.rcvd else 'no close frame'})"
            self._last_heard = time.monotonic()
            try:
                msg = M.parse_message(frame)
            except M.ProtocolError as err:
                print(f"task server {self.name}: bad message: {err}", file=sys.stderr)
                continue
            try:
                self._dispatch(msg)
            except Exception as err:  # a listener bug must not end supervision silently
                print(
                    f"task server {self.name}: listener failed on {msg.type}: {err!r}",  # type: ignore[attr-defined]
                    file=sys.stderr,
                )

    def _dispatch(self, msg: BaseModel) -> None:
        lst = self._listener
        assert lst is not None
        if isinstance(msg, M.Started):
            if msg.id in self._inflight:
                lst.action_started(msg.id)
        elif isinstance(msg, M.EventMsg):
            lst.action_event(msg.id, msg.event)
        elif isinstance(msg, M.Ack):
            if msg.op == "cancel" and msg.id in self.fenced:
                if msg.ok:  # still being cancelled: ask again in a heartbeat
                    self._later(
                        self.welcome.heartbeat_s if self.welcome else 0.5, self._requery, msg.id
                    )
                else:
                    self._confirmed(msg.id, msg.message or "gone")
        elif isinstance(msg, M.Finished):
            if msg.id in self.fenced:
                self._confirmed(msg.id, f"finished ({msg.status})")
            if self._inflight.pop(msg.id, None) is None:
                return
            status, message = msg.status, msg.message
            if status == "cancelled":
                status, message = "error", message or "cancelled on the task server"
            lst.action_finished(msg.id, ActionOutcome(status, msg.duration_s, msg.cost, message))
        elif isinstance(msg, M.Error):
            if msg.id is not None and self._inflight.pop(msg.id, None) is not None:
                refused = ActionOutcome("error", message=f"{msg.code}: {msg.message}")
                lst.action_finished(msg.id, refused)
            elif msg.id is None:
                print(f"task server {self.name}: {msg.code}: {msg.message}", file=sys.stderr)

    def _fail_inflight(self, message: str) -> None:
        lst = self._listener
        assert lst is not None
        lost = sorted(self._inflight)
        requests = dict(self._inflight)
        self._inflight.clear()
        self._given_up.update(lost)
        now = time.monotonic()
        fenced = getattr(lst, "action_fenced", None)
        for rid in lost:
            bound = self._fence_bound(requests[rid].action)
            if bound is None:
                lst.action_finished(rid, ActionOutcome("error", message=message))
                continue
            self.fenced[rid] = requests[rid].action
            if fenced is not None:
                fenced(rid, self.name, message)
            delay = max(0.0, self._last_heard + bound - now)
            why = f"{message}; fenced: the task server's warden ends the action {bound:g} s after its last message"
            self._later(delay, lst.action_finished, rid, ActionOutcome("error", message=why))

    def _fence_bound(self, action: str) -> float | None:
        """Seconds after the server's last message by which the warden has
        killed this action (None: the server announced no warden)."""
        w = self.welcome
        if w is None or w.lease_s is None:
            return None
        grace = next((a.kill_grace_s for a in w.actions if a.name == action), None)
        return w.heartbeat_s + w.lease_s + (grace or 0.0) + FENCE_SLACK_S

    def _later(self, delay: float, fn: Callable[..., None], *args: object) -> None:
        loop = asyncio.get_running_loop()

        def fire() -> None:
            self._timers.discard(handle)
            fn(*args)

        handle = loop.call_later(delay, fire)
        self._timers.add(handle)

    def _requery(self, rid: str) -> None:
        if rid in self.fenced and self._ws is not None:
            task = asyncio.ensure_future(self._send(M.Cancel(id=rid)))
            task.add_done_callback(lambda t: t.exception())

    def _confirmed(self, rid: str, how: str) -> None:
        if self.fenced.pop(rid, None) is None:
            return
        cleared = getattr(self._listener, "fence_cleared", None)
        if cleared is not None:
            cleared(rid, self.name, f"confirmed by task server {self.name!r}: {how}")

    def clear_fence(self, request_id: str) -> bool:
        """Forget a fence without the server's word (an operator's decision)."""
        return self.fenced.pop(request_id, None) is not None

    async def _send(self, msg: BaseModel) -> bool:
        ws = self._ws
        if ws is None:
            return False
        try:
            await ws.send(M.encode(msg))
        except ConnectionClosed:
            return False
        return True

    # ------------------------------------------------------- ActionBackend
    async def submit(self, request: ActionRequest) -> None:
        """Send one execute; raise :class:`TaskServerUnreachable` when down."""
        if not self.connected.is_set():
            raise TaskServerUnreachable(self.name, self.url, "not connected")
        rid = request.request_id
        self._inflight[rid] = request
        ok = await self._send(
            M.Execute(
                id=rid,
                task=request.task,
                action=request.action,
                parameters=dict(request.parameters),
            )
        )
        if not ok:
            self._inflight.pop(rid, None)
            raise TaskServerUnreachable(self.name, self.url, "connection lost while sending")

    async def cancel(self, request_id: str) -> None:
        if request_id in self._inflight:
            # The listener has already dropped the instance; the final
            # "finished" (cancelled) is not reported again.
            self._inflight.pop(request_id, None)
            await self._send(M.Cancel(id=request_id))

    def _suspendable(self, request_id: str) -> bool:
        req = self._inflight.get(request_id)
        if req is None or self.welcome is None:
            return False
        return any(a.name == req.action and a.suspendable for a in self.welcome.actions)

    async def suspend(self, request_id: str) -> bool:
        return self._suspendable(request_id) and await self._send(M.Suspend(id=request_id))

    async def resume(self, request_id: str) -> bool:
        return request_id in self._inflight and await self._send(M.Resume(id=request_id))

    async def close(self) -> None:
        self._closing = True
        for handle in list(self._timers):
            handle.cancel()
        self._timers.clear()
        if self._beat is not None:
            self._beat.cancel()
        ws = self._ws
        if ws is not None:
            with contextlib.suppress(Exception):
                await asyncio.wait_for(ws.close(), 1.0)
        if self._supervisor is not None:
            self._supervisor.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await self._supervisor

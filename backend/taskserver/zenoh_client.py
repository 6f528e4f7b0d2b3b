"""The executor's client of one PN Task Server over Zenoh.

Same ``ActionBackend`` as the websocket client (:class:`TaskServerClient`,
whose report handling it shares): ``execute`` and ``cancel``/``suspend``/
``resume`` are queries, reports arrive as publications on the client's own
key, presence is liveliness (keys: :mod:`backend.taskserver.zenoh_keys`).

Faults: the server is lost when its liveliness token is deleted (a killed
process: Zenoh sees its socket close at once, a frozen one within the
session lease) or when it sends no heartbeat for ``dead_after_s``. Every
request in flight then ends at once with status ``error``, so the net takes
its recovery branch; the client keeps trying ``hello`` with a capped
back-off and, once welcomed again, cancels the requests it gave up and
never re-sends them.
"""

from __future__ import annotations

import asyncio
import contextlib
import secrets
import time
from typing import TYPE_CHECKING, Unpack

from pydantic import BaseModel

from backend.petri.action_reports import ActionListener
from backend.taskserver import protocol as M
from backend.taskserver.client import ClientOptions, TaskServerClient, TaskServerUnreachable
from backend.taskserver.zenoh_keys import ServerKeys
from backend.zenohnet.session import (
    Declared,
    SessionSpec,
    ZenohConfigError,
    open_session,
    query,
    to_loop,
)

if TYPE_CHECKING:
    import zenoh


class ZenohTaskServerClient(TaskServerClient):
    """One task server reached through a Zenoh session."""

    def __init__(
        self,
        name: str,
        spec: SessionSpec,
        token: str,
        *,
        server_name: str | None = None,
        **options: Unpack[ClientOptions],
    ) -> None:
        super().__init__(name, spec.describe(), token, **options)
        self.spec = spec
        self.keys = ServerKeys(server_name or name)
        self.client_id = f"{self.client_name}.{secrets.token_hex(8)}"
        self._session: zenoh.Session | None = None
        self._declared: list[Declared] = []
        self._last_heard = 0.0
        self._present = asyncio.Event()
        self.last_problem: str | None = None

    # ------------------------------------------------------------ connect
    def _hello(self) -> bytes:
        return M.encode(
            M.Hello(version=M.PROTOCOL_VERSION, token=self.token, client=self.client_id)
        ).encode()

    async def _ask(self, key: str, msg: BaseModel | None) -> BaseModel:
        """One query to the server; its answer as a protocol message."""
        payload = M.encode(msg).encode() if msg is not None else b""
        try:
            raw, _ = await query(
                self._session,
                key,
                payload,
                attachment=self._hello(),
                timeout_s=self.connect_timeout_s,
            )
        except (TimeoutError, ConnectionError) as err:
            raise TaskServerUnreachable(self.name, self.url, f"no answer ({err})") from None
        try:
            return M.parse_message(raw)
        except M.ProtocolError as err:
            raise TaskServerUnreachable(self.name, self.url, f"bad answer ({err})") from None

    async def _open_session(self) -> None:
        try:
            self._session = await asyncio.to_thread(open_session, self.spec)
        except (ConnectionError, ZenohConfigError) as err:
            raise TaskServerUnreachable(self.name, self.url, f"cannot connect ({err})") from None
        loop = asyncio.get_running_loop()
        lv = self._session.liveliness()
        self._declared = [
            lv.declare_token(self.keys.client_alive(self.client_id)),
            self._session.declare_subscriber(
                self.keys.to(self.client_id), to_loop(loop, self._on_report)
            ),
            self._session.declare_subscriber(self.keys.heartbeat, to_loop(loop, self._on_beat)),
            lv.declare_subscriber(self.keys.alive, to_loop(loop, self._on_presence), history=True),
        ]

    async def _welcome(self) -> None:
        reply = await self._ask(self.keys.hello, None)
        if isinstance(reply, M.Error):
            raise TaskServerUnreachable(
                self.name, self.url, f"refused the connection: {reply.code}: {reply.message}"
            )
        if not isinstance(reply, M.Welcome):
            raise TaskServerUnreachable(self.name, self.url, f"unexpected {reply.type}")  # type: ignore[attr-defined]
        self.welcome = reply
        self.connections += 1
        self._last_heard = time.monotonic()
        self.connected.set()
        # Requests given up while the server was unreachable may still run
        # there (it was only cut off): cancel them, never re-send them.
        for rid in sorted(self._given_up | set(self.fenced)):
            with contextlib.suppress(TaskServerUnreachable):
                answer = await self._ask(self.keys.control, M.Cancel(id=rid))
                if rid in self.fenced:
                    self._dispatch(answer)  # the server's word on a fenced request
        self._given_up.clear()

    async def start(self, listener: ActionListener) -> None:
        """Open the session, get ``welcome`` (raise :class:`TaskServerUnreachable`), supervise."""
        self._listener = listener
        await self._open_session()
        try:
            await self._welcome()
        except TaskServerUnreachable:
            await self._close_session()
            raise
        self._supervisor = asyncio.create_task(self._supervise())

    # ------------------------------------------------------------ reports
    def _on_report(self, sample: zenoh.Sample) -> None:
        self._last_heard = time.monotonic()
        try:
            msg = M.parse_message(sample.payload.to_bytes())
        except M.ProtocolError:
            return
        if self.connected.is_set():
            self._report(msg)

    def _report(self, msg: BaseModel) -> None:
        try:
            self._dispatch(msg)
        except Exception as err:  # a listener bug must not end supervision silently
            import sys

            print(f"task server {self.name}: listener failed: {err!r}", file=sys.stderr)

    def _on_beat(self, sample: zenoh.Sample) -> None:
        self._last_heard = time.monotonic()

    @property
    def silent_s(self) -> float:
        """Seconds since the server was last heard (heartbeat or report)."""
        return time.monotonic() - self._last_heard

    def _on_presence(self, sample: zenoh.Sample) -> None:
        import zenoh

        if sample.kind == zenoh.SampleKind.DELETE:
            self._present.clear()
            if self.connected.is_set():
                self._lose("liveliness token deleted (the server is gone)")
        else:
            self._present.set()

    def _lose(self, reason: str) -> None:
        self.connected.clear()
        self.losses += 1
        self.last_problem = reason
        self._fail_inflight(f"task server {self.name!r} at {self.url} lost: {reason}")

    async def _supervise(self) -> None:
        delay = self.reconnect_delay_s
        beat = M.encode(M.Heartbeat()).encode()
        while not self._closing:
            assert self.welcome is not None
            period = self.welcome.heartbeat_s
            if self.connected.is_set():
                await asyncio.sleep(period)
                self._session.put(self.keys.from_client(self.client_id), beat)
                silent = time.monotonic() - self._last_heard
                if self.connected.is_set() and silent > self.welcome.dead_after_s:
                    self._lose(f"no heartbeat for {self.welcome.dead_after_s:g} s")
                continue
            if not self.reconnect:
                return
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._present.wait(), delay)
            try:
                await self._welcome()
                delay = self.reconnect_delay_s
            except TaskServerUnreachable:
                delay = min(delay * 2, self.reconnect_max_delay_s)

    # ------------------------------------------------------- ActionBackend
    async def _send(self, msg: BaseModel) -> bool:
        if self._session is None or not self.connected.is_set():
            return False
        key = self.keys.execute if isinstance(msg, M.Execute) else self.keys.control
        try:
            reply = await self._ask(key, msg)
        except TaskServerUnreachable:
            if isinstance(msg, M.Execute):
                # The query may have reached the server: cancel it when the
                # server answers again, never run it twice.
                self._given_up.add(msg.id)
            return False
        if isinstance(msg, M.Execute):
            self._report(reply)
            return True
        if isinstance(reply, M.Ack) and reply.id in self.fenced:
            self._dispatch(reply)
        return isinstance(reply, M.Ack) and reply.ok

    def _requery(self, rid: str) -> None:
        # The websocket client asks again while its socket is open; here, while welcomed.
        if rid in self.fenced and self.connected.is_set():
            task = asyncio.ensure_future(self._send(M.Cancel(id=rid)))
            task.add_done_callback(lambda t: t.exception())

    async def _close_session(self) -> None:
        for entity in reversed(self._declared):
            with contextlib.suppress(Exception):
                entity.undeclare()
        self._declared = []
        if self._session is not None:
            session, self._session = self._session, None
            await asyncio.to_thread(session.close)

    async def close(self) -> None:
        self._closing = True
        self.connected.clear()
        if self._supervisor is not None:
            self._supervisor.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await self._supervisor
        await self._close_session()

"""The PN Task Server over Zenoh: the same messages and guarantees as websocket v1.

The actions, their parameters, idempotent request ids and the per-request
order ``started``, ``event``/``progress``..., ``finished`` are those of
:class:`~backend.taskserver.server.TaskServer`, which this module drives;
only the carriage differs (keys in :mod:`backend.taskserver.zenoh_keys`):
``execute`` and ``cancel``/``suspend``/``resume`` are queries answered with
the first message (``started``, ``error``, ``ack``), the request's later
messages are publications to its client, presence is liveliness.

A client is dropped, and the actions it owns are cancelled, when its
liveliness token is deleted (its process died, its session closed) or it
sends no heartbeat for ``dead_after_s``: a robot never keeps moving for a
supervisor that is gone. Zenoh callbacks run on Zenoh threads and are handed
to the event loop (:func:`backend.zenohnet.session.to_loop`).
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

from pydantic import BaseModel

from backend.taskserver import protocol as M
from backend.taskserver.server import TaskServer
from backend.taskserver.zenoh_keys import ServerKeys, check_chunk
from backend.zenohnet.session import Declared, SessionSpec, open_session, to_loop

if TYPE_CHECKING:  # zenoh is imported when the session opens
    import zenoh


class _ZenohClient:
    """One executor as the server sees it; stands where a websocket connection stands.

    ``send`` publishes to the client's key, except while a query is being
    answered: then the immediate answer is captured for the reply.
    """

    def __init__(self, session: zenoh.Session, key: str) -> None:
        self.session = session
        self.key = key
        self.alive = True
        self.capture: list[BaseModel] | None = None
        self.last_seen = time.monotonic()

    def send(self, msg: BaseModel) -> None:
        if self.capture is not None:
            self.capture.append(msg)
        elif self.alive:
            import zenoh

            # Reports are never dropped under congestion (a websocket send
            # waits too): Zenoh blocks, and closes a link stuck for long.
            self.session.put(
                self.key, M.encode(msg).encode(), congestion_control=zenoh.CongestionControl.BLOCK
            )


class ZenohTaskServer:
    """Serves one :class:`TaskServer`'s actions on a Zenoh session."""

    def __init__(self, server: TaskServer, spec: SessionSpec) -> None:
        self.server = server
        self.spec = spec
        self.keys = ServerKeys(server.config.server.name)
        self.clients: dict[str, _ZenohClient] = {}
        self.session: zenoh.Session | None = None

    @property
    def log(self) -> Callable[[str], None]:
        return self.server.log

    async def serve(
        self, ready: Callable[[str], None] | None = None, stop: asyncio.Event | None = None
    ) -> None:
        """Open the session, declare the keys and serve until ``stop`` is set.

        Raises:
            ConnectionError: the endpoints cannot be reached or listened on.
        """
        self.server._guard()  # the warden and its lease, as for websocket v1
        try:
            await self._serve(ready, stop)
        finally:
            if self.server._lease is not None:
                self.server._lease.cancel()
            if self.server.warden is not None:
                await asyncio.to_thread(self.server.warden.close)

    async def _serve(self, ready: Callable[[str], None] | None, stop: asyncio.Event | None) -> None:
        loop = asyncio.get_running_loop()
        session = await asyncio.to_thread(open_session, self.spec)
        self.session = session
        keys = self.keys
        declared: list[Declared] = []
        try:
            for key, kind in (
                (keys.hello, "hello"),
                (keys.execute, "execute"),
                (keys.control, "control"),
            ):
                declared.append(
                    session.declare_queryable(
                        key, to_loop(loop, lambda q, kind=kind: self._spawn_query(kind, q))
                    )
                )
            declared.append(
                session.liveliness().declare_subscriber(
                    keys.clients, to_loop(loop, self._on_client_presence), history=True
                )
            )
            declared.append(
                session.declare_subscriber(keys.from_any, to_loop(loop, self._on_client_beat))
            )
            declared.append(session.liveliness().declare_token(keys.alive))
            beat = asyncio.create_task(self._beat())
            if ready is not None:
                ready(f"{self.spec.describe()} key {keys.prefix}")
            await (stop.wait() if stop is not None else asyncio.Future())
            beat.cancel()
            for req in list(self.server.running.values()):
                await req.run.cancel()
        finally:
            for entity in reversed(declared):
                with contextlib.suppress(Exception):
                    entity.undeclare()
            await asyncio.to_thread(session.close)

    # --------------------------------------------------------------- clients
    def _client(self, cid: str) -> _ZenohClient:
        client = self.clients.get(cid)
        if client is None:
            client = _ZenohClient(self.session, self.keys.to(cid))
            self.clients[cid] = client
        return client

    def _drop(self, cid: str, why: str) -> None:
        client = self.clients.pop(cid, None)
        if client is None:
            return
        client.alive = False
        for req in list(self.server.running.values()):
            if req.owner is client:
                self.log(f"client {cid} {why}: cancelling {req.id}")
                self.server._spawn(req.run.cancel())

    def _on_client_presence(self, sample: zenoh.Sample) -> None:
        import zenoh

        if sample.kind == zenoh.SampleKind.DELETE:
            self._drop(ServerKeys.last_chunk(sample.key_expr), "gone (liveliness token deleted)")

    def _on_client_beat(self, sample: zenoh.Sample) -> None:
        client = self.clients.get(ServerKeys.last_chunk(sample.key_expr))
        if client is not None:
            client.last_seen = time.monotonic()

    async def _beat(self) -> None:
        spec = self.server.config.server
        frame = M.encode(M.Heartbeat()).encode()
        while True:
            await asyncio.sleep(spec.heartbeat_s)
            self.session.put(self.keys.heartbeat, frame)
            now = time.monotonic()
            for cid, client in list(self.clients.items()):
                if now - client.last_seen > spec.dead_after_s:
                    self._drop(cid, f"silent for {spec.dead_after_s:g} s")

    # --------------------------------------------------------------- queries
    def _spawn_query(self, kind: str, query: zenoh.Query) -> None:
        self.server._spawn(self._answer(kind, query))

    async def _answer(self, kind: str, query: zenoh.Query) -> None:
        try:
            reply = await self._handle(kind, query)
        except Exception as err:  # never let one query take the server down
            self.log(f"{kind} query: internal error {err!r}")
            reply = M.Error(code="internal", message=f"task server internal error: {err}")
        try:
            query.reply(query.key_expr, M.encode(reply).encode())
        finally:
            query.drop()

    async def _handle(self, kind: str, query: zenoh.Query) -> BaseModel:
        raw = query.attachment.to_bytes() if query.attachment is not None else b""
        try:
            hello = M.parse_message(raw)
        except M.ProtocolError as err:
            return M.Error(code="bad_message", message=f"attachment (hello): {err.problem}")
        answer = self.server.admit(hello)
        if isinstance(answer, M.Error):
            if answer.code == "unauthorized":
                self.log(f"refused {kind} query: wrong token")
            return answer
        assert isinstance(hello, M.Hello)
        try:
            cid = check_chunk("hello.client", hello.client)
        except ValueError as err:
            return M.Error(code="bad_message", message=str(err))
        client = self._client(cid)
        client.last_seen = time.monotonic()
        if kind == "hello":
            return answer
        try:
            msg = M.parse_message(query.payload.to_bytes() if query.payload is not None else b"")
        except M.ProtocolError as err:
            return M.Error(code="bad_message", message=err.problem)
        expected = (M.Execute,) if kind == "execute" else (M.Cancel, M.Suspend, M.Resume)
        if not isinstance(msg, expected):
            return M.Error(
                code="bad_message",
                message=f"unexpected message {msg.type!r} on {kind}",  # type: ignore[attr-defined]
            )
        # The immediate answer (started, error, stored finished, ack) is sent
        # synchronously by the task server: capture it for the reply.
        client.capture = []
        try:
            if isinstance(msg, M.Execute):
                self.server._execute(client, msg)  # type: ignore[arg-type]
            else:
                await self.server._control(client, msg)  # type: ignore[arg-type]
            captured = client.capture
        finally:
            client.capture = None
        return captured[0] if captured else M.Error(code="internal", message="no answer")

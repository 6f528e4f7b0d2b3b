"""Websocket connections: how many, and how slow a client may be.

A service that accepts every websocket can be exhausted by one client
opening thousands; a client that stops reading fills its TCP window, and
then every send to it waits forever, holding its subscriber and its
buffers. So, for every websocket route alike:

* at most ``max_total`` connections at once, and ``max_per_client`` from one
  client address; one more is refused at the handshake (HTTP 429 in the JSON
  error shape where the server supports a denial response, else close code
  4429);
* a message the client has not taken within ``send_timeout_s`` drops the
  connection with close code 4408. Records live in the store, so the client
  reconnects with ``?after=<last seq>`` and gets everything it missed.

The connection's :class:`~backend.api.ws_frames.FrameWriter` (when the
server is uvicorn's sans-I/O protocol) is made here and put in the scope
under :data:`FRAME_WRITER`, so the deadline and the direct writes share one
notion of "dropped": a dropped client gets no more direct writes. Direct writes
never wait; they stop as soon as the client's transport is paused, and the
sends that then wait are the ones the deadline bounds. With a writer the
4408 close frame is queued behind what the transport holds and the
connection is aborted ``3 * send_timeout_s`` later (an ASGI close would
wait for a buffer the client never drains).
"""

from __future__ import annotations

import asyncio
import contextlib
from collections import Counter

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from backend.api.security import refuse
from backend.api.ws_frames import FrameWriter

CLOSE_TOO_SLOW = 4408
CLOSE_TOO_MANY = 4429
FRAME_WRITER = "rtm.frame_writer"  # scope key of the connection's FrameWriter, if any


class ClientTooSlow(Exception):
    """Raised into the app's send once its client was dropped for not reading."""


class WebsocketLimits:
    """Cap websocket connections and drop clients that do not read."""

    def __init__(
        self, app: ASGIApp, max_total: int, max_per_client: int, send_timeout_s: float
    ) -> None:
        self.app = app
        self.max_total = max_total
        self.max_per_client = max_per_client
        self.send_timeout_s = send_timeout_s
        self.total = 0
        self.per_client: Counter[str] = Counter()

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "websocket":
            await self.app(scope, receive, send)
            return
        client = str((scope.get("client") or ("unknown",))[0])
        if self.total >= self.max_total or self.per_client[client] >= self.max_per_client:
            which = (
                f"{self.max_total} in all"
                if self.total >= self.max_total
                else f"{self.max_per_client} from {client}"
            )
            await refuse(
                scope,
                receive,
                send,
                429,
                "too_many_websockets",
                f"too many websocket connections ({which}); close one and retry",
                element="websocket",
            )
            return
        self.total += 1
        self.per_client[client] += 1
        dropped = False
        deadline = _SendDeadline(self.send_timeout_s)
        writer = FrameWriter.of(send)
        if writer is not None:
            scope = {**scope, FRAME_WRITER: writer}

        async def bounded(message: Message) -> None:
            nonlocal dropped
            if dropped:
                if message["type"] == "websocket.close":
                    return  # closed already, with the reason
                raise ClientTooSlow
            if message["type"] != "websocket.send":
                await send(message)
                return
            deadline.begin()
            try:
                await send(message)
            except asyncio.CancelledError:
                if not deadline.expired:
                    raise  # cancelled by the app, not by the deadline
                asyncio.current_task().uncancel()  # type: ignore[union-attr]
                dropped = True
                reason = f"no message taken in {self.send_timeout_s:g} s"
                if writer is not None:
                    writer.drop(CLOSE_TOO_SLOW, reason, linger_s=3 * self.send_timeout_s)
                    raise ClientTooSlow from None
                close = {"type": "websocket.close", "code": CLOSE_TOO_SLOW, "reason": reason}
                with contextlib.suppress(Exception):
                    await asyncio.wait_for(send(close), self.send_timeout_s)
                raise ClientTooSlow from None
            finally:
                deadline.end()

        try:
            await self.app(scope, receive, bounded)
        except ClientTooSlow:
            pass
        finally:
            self.total -= 1
            self.per_client[client] -= 1
            if not self.per_client[client]:
                del self.per_client[client]
            deadline.close()


class _SendDeadline:
    """One connection's send deadline, armed as one timer per
    ``timeout_s`` rather than one per message.

    A fan-out sends tens of thousands of frames a second, nearly all taken
    by the transport at once; an ``asyncio.timeout`` around each of them
    created and cancelled a timer handle per frame, about a fifth of the
    event loop's time under load. Here a send only notes when it began; the
    timer, when it fires, cancels the sending task if that send is still
    waiting after ``timeout_s`` (and re-arms for a later send otherwise).
    """

    def __init__(self, timeout_s: float) -> None:
        self.timeout_s = timeout_s
        self.loop = asyncio.get_running_loop()
        self.since: float | None = None  # when the send now waiting began
        self.task: asyncio.Task[object] | None = None
        self.timer: asyncio.TimerHandle | None = None
        self.expired = False

    def begin(self) -> None:
        self.since = self.loop.time()
        self.task = asyncio.current_task()
        if self.timer is None:
            self.timer = self.loop.call_at(self.since + self.timeout_s, self._check)

    def end(self) -> None:
        self.since = None
        self.task = None

    def _check(self) -> None:
        self.timer = None
        if self.since is None or self.task is None:
            return  # no send waiting: the next one arms the timer again
        due = self.since + self.timeout_s
        if self.loop.time() >= due:
            self.expired = True
            self.task.cancel()
        else:
            self.timer = self.loop.call_at(due, self._check)

    def close(self) -> None:
        if self.timer is not None:
            self.timer.cancel()
            self.timer = None

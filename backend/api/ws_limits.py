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
"""

from __future__ import annotations

import asyncio
import contextlib
from collections import Counter

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from backend.api.security import refuse

CLOSE_TOO_SLOW = 4408
CLOSE_TOO_MANY = 4429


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

        async def bounded(message: Message) -> None:
            nonlocal dropped
            if dropped:
                if message["type"] == "websocket.close":
                    return  # closed already, with the reason
                raise ClientTooSlow
            if message["type"] != "websocket.send":
                await send(message)
                return
            try:
                # asyncio.timeout, not wait_for: the send stays in the app's
                # own task (no task per message, no reordering)
                async with asyncio.timeout(self.send_timeout_s):
                    await send(message)
            except TimeoutError:
                dropped = True
                close = {
                    "type": "websocket.close",
                    "code": CLOSE_TOO_SLOW,
                    "reason": f"no message taken in {self.send_timeout_s:g} s",
                }
                with contextlib.suppress(Exception):
                    await asyncio.wait_for(send(close), self.send_timeout_s)
                raise ClientTooSlow from None

        try:
            await self.app(scope, receive, bounded)
        except ClientTooSlow:
            pass
        finally:
            self.total -= 1
            self.per_client[client] -= 1
            if not self.per_client[client]:
                del self.per_client[client]

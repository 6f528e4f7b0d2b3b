"""Whole websocket frames written straight to a connection's transport.

The fan-out sends every record to every client. Through ASGI each message
is one ``websocket.send``: starlette, the middleware, uvicorn's framing and
one socket write syscall per frame per client, ~15-20 us of the event loop
each, ~26,000 frames a second for 50 clients at 200 firings/s. A server's
frames are never masked (RFC 6455, section 5.1), so a text frame is the
same bytes for every client: :func:`text_frames` builds a publish's frames
once, and :class:`FrameWriter` hands them to each connection's transport in
one write, below ASGI. The frames stay separate messages on the wire.

This only works on a connection whose protocol is known: uvicorn's
sans-I/O websockets protocol without extensions (``rtm serve`` runs it with
permessage-deflate off). :meth:`FrameWriter.of` returns ``None`` for any
other server or protocol, and the hub then sends through ASGI as before.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable
from typing import Any

from websockets.protocol import State

try:
    from uvicorn.protocols.websockets.websockets_sansio_impl import WebSocketsSansIOProtocol
except ImportError:  # another ASGI server, or a uvicorn without it: ASGI sends only
    WebSocketsSansIOProtocol = None  # type: ignore[assignment,misc]

_TEXT_FIN = 0x81  # FIN bit + opcode 0x1 (text), RFC 6455 section 5.2


def text_frame(payload: bytes) -> bytes:
    """One unmasked, unfragmented text frame (RFC 6455, section 5.2): the
    7-bit length, or 126 and a 16-bit one, or 127 and a 64-bit one."""
    n = len(payload)
    if n < 126:
        head = struct.pack("!BB", _TEXT_FIN, n)
    elif n < 1 << 16:
        head = struct.pack("!BBH", _TEXT_FIN, 126, n)
    else:
        head = struct.pack("!BBQ", _TEXT_FIN, 127, n)
    return head + payload


def text_frames(messages: Iterable[str]) -> bytes:
    """Consecutive text frames, one per message, as one byte string."""
    return b"".join(text_frame(m.encode()) for m in messages)


class FrameWriter:
    """Writes prepared frames to one uvicorn websocket connection.

    :meth:`ready` says whether a write now is safe and in order: the
    handshake is done, no close was sent or received, the transport is not
    paused (its buffer is under the high-water mark, so a client that stops
    reading soon makes it False and the hub falls back to the ASGI send,
    whose deadline drops the client), and the client was not dropped.
    uvicorn's own writes (pings, close) are synchronous whole frames on the
    same transport, so they never split one of these.
    """

    def __init__(self, protocol: Any) -> None:
        self._protocol = protocol
        self.transport = protocol.transport
        self.retired = False

    @classmethod
    def of(cls, send: Any) -> FrameWriter | None:
        """The writer for the connection behind uvicorn's ASGI ``send``, or
        ``None`` when ``send`` is not that (another server, a wrapped send,
        a test's peer) or the connection negotiated an extension."""
        protocol = getattr(send, "__self__", None)
        if WebSocketsSansIOProtocol is None or not isinstance(protocol, WebSocketsSansIOProtocol):
            return None
        if protocol.transport is None or protocol.conn.extensions:
            return None
        return cls(protocol)

    def ready(self) -> bool:
        p = self._protocol
        return (
            not self.retired
            and p.handshake_complete
            and not p.close_sent
            and not p.disconnected
            and p.conn.state is State.OPEN
            and p.writable.is_set()
            and not self.transport.is_closing()
        )

    def write(self, frames: bytes) -> None:
        """Frames from :func:`text_frames`; only after :meth:`ready`."""
        self.transport.write(frames)

    def drop(self, code: int, reason: str, linger_s: float) -> None:
        """Drop a client that stopped reading: its close frame goes behind
        what the transport already holds (an ASGI close would wait for the
        buffer to drain, which it never does); no direct write follows, and
        the connection is aborted after ``linger_s`` unless it has closed by
        then, so a stalled one holds neither its buffer nor its socket for
        ever."""
        self.retired = True
        p = self._protocol
        if not p.close_sent and p.conn.state is State.OPEN:
            p.conn.send_close(code, reason)
            self.transport.write(b"".join(p.conn.data_to_send()))
            p.close_sent = True  # uvicorn then refuses further sends, as after a close
        p.loop.call_later(linger_s, self._abort)

    def _abort(self) -> None:
        if not self._protocol.disconnected:  # not closed in the meantime
            self.transport.abort()

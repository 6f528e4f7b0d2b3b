"""The socket ``rtm serve`` binds for uvicorn: accepted connections get
TCP_NODELAY, so a kept-alive client does not meet Nagle's algorithm plus
its own delayed ACK (a ~40 ms stall per request)."""

from __future__ import annotations

import asyncio
import socket

import pytest

from backend.commands._common import UsageError
from backend.commands.serve import _listen


def test_accepted_connections_have_tcp_nodelay():
    listener = _listen("127.0.0.1", 0)
    port = listener.getsockname()[1]

    async def main() -> int:
        accepted: asyncio.Future[int] = asyncio.get_running_loop().create_future()

        class Probe(asyncio.Protocol):
            def connection_made(self, transport):
                sock = transport.get_extra_info("socket")
                accepted.set_result(sock.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY))
                transport.close()

        server = await asyncio.get_running_loop().create_server(Probe, sock=listener)
        async with server:
            _, writer = await asyncio.open_connection("127.0.0.1", port)
            flag = await asyncio.wait_for(accepted, 10)
            writer.close()
            return flag

    assert asyncio.run(main()) != 0


def test_a_busy_port_is_a_usage_error_naming_it():
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(UsageError, match=f"--port {port}: cannot listen on 127.0.0.1:{port}"):
            _listen("127.0.0.1", port)

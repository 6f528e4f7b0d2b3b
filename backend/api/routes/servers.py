"""Task servers with their health, and the local processes of the service:
over REST and, live, over the ``/ws/servers`` websocket."""

from __future__ import annotations

import asyncio
import contextlib

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from backend.api.deps import ServicesDep
from backend.services.server_health import (
    ProcessView,
    ServerView,
    health_message,
    processes_view,
    servers_view,
)

router = APIRouter(tags=["servers"])

WATCH_S = 0.25  # how often the websocket compares the picture with the last one sent
REFRESH_S = 5.0  # a fresh message at least this often (its t says the service is alive)


@router.get("/api/servers")
def list_servers(services: ServicesDep) -> list[ServerView]:
    """Every task server of the location map: connected, last heartbeat,
    protocol version, hosted and running actions, problem, last error,
    reconnects, and its local process if the service started it."""
    return servers_view(services)


@router.get("/api/processes")
def list_processes(services: ServicesDep) -> list[ProcessView]:
    """The local processes of the service's local-process file and their state."""
    return processes_view(services)


@router.websocket("/ws/servers")
async def servers_socket(ws: WebSocket) -> None:
    """``{"type": "servers", "t", "servers", "processes"}`` on connect and
    whenever something in it changes (at most every 0.25 s), and every 5 s."""
    services = ws.app.state.services
    await ws.accept()
    closed = asyncio.ensure_future(_until_closed(ws))
    last, sent_at = None, 0.0
    try:
        while not closed.done():
            msg = health_message(services)
            key = msg.model_dump_json(exclude={"t"})
            if key != last or msg.t - sent_at >= REFRESH_S:
                await ws.send_text(msg.model_dump_json())
                last, sent_at = key, msg.t
            await asyncio.wait({closed}, timeout=WATCH_S)
    except (WebSocketDisconnect, RuntimeError):
        pass  # the client went away between two messages
    finally:
        closed.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await closed


async def _until_closed(ws: WebSocket) -> None:
    with contextlib.suppress(WebSocketDisconnect, RuntimeError):
        while True:
            await ws.receive_text()

"""The executor's client of a task server, by transport (websocket v1 or Zenoh).

The location file says which (``transport``); both clients speak the same
protocol and implement the same ActionBackend, so a run mixes them freely.
The Zenoh client is imported only when a server uses it.
"""

from __future__ import annotations

from typing import Literal

from backend.taskserver.client import TaskServerClient


def client_for(
    name: str,
    *,
    url: str,
    token: str,
    transport: Literal["websocket", "zenoh"] = "websocket",
    connect: str | None = None,
    zenoh_config: str | None = None,
    connect_timeout_s: float = 3.0,
) -> TaskServerClient:
    """The client of task server ``name`` at its location-file address."""
    if transport == "zenoh":
        from backend.taskserver.zenoh_client import ZenohTaskServerClient
        from backend.zenohnet.session import SessionSpec

        spec = SessionSpec(
            mode="client",
            connect=(connect or "",),
            config_file=zenoh_config,
            connect_timeout_s=connect_timeout_s,
        )
        return ZenohTaskServerClient(name, spec, token, connect_timeout_s=connect_timeout_s)
    return TaskServerClient(name, url, token, connect_timeout_s=connect_timeout_s)

"""The executor's client of a task server, by transport (websocket v1 or Zenoh).

The location file says which (``transport``); both clients speak the same
protocol and implement the same ActionBackend, so a run mixes them freely.
The Zenoh client is imported only when a server uses it.
"""

from __future__ import annotations

from typing import Literal, Protocol

from backend.taskserver.client import TaskServerClient

Transport = Literal["websocket", "zenoh"]


class Address(Protocol):
    """A task server's address as the location file gives it (structurally)."""

    url: str
    token: str
    transport: Transport
    connect: str | None
    zenoh_config: str | None


def client_of(name: str, address: Address, connect_timeout_s: float = 3.0) -> TaskServerClient:
    """The client of task server ``name`` at a location-file ``address``."""
    if address.transport == "zenoh":
        from backend.taskserver.zenoh_client import ZenohTaskServerClient
        from backend.zenohnet.session import SessionSpec

        spec = SessionSpec(
            mode="client",
            connect=(address.connect or "",),
            config_file=address.zenoh_config,
            connect_timeout_s=connect_timeout_s,
        )
        return ZenohTaskServerClient(name, spec, address.token, connect_timeout_s=connect_timeout_s)
    return TaskServerClient(name, address.url, address.token, connect_timeout_s=connect_timeout_s)

"""The location file: which PN Task Server hosts each primitive action.

Paper IV: "he/she must initially define in a file the location of the
different primitive actions and then the software will know where to direct
a request for such a service", so distribution is transparent to the net
designer. Format (TOML)::

    [servers.arm]
    url = "ws://127.0.0.1:8765"
    token = "..."              # or token_env = "RTM_ARM_TOKEN"

    [servers.vision]           # the same protocol over Zenoh
    transport = "zenoh"
    connect = "tcp/127.0.0.1:7447"   # a router (client mode), or a peer's endpoint
    token = "..."
    # zenoh_config = "zenoh.json5"   # TLS/mTLS, access control (docs/taskserver-protocol.md)

    [actions]
    move_fast = "arm"          # the action of that name in any primitive task
    "p_locate/blob" = "vision" # one primitive task's action (takes precedence)

An action not listed falls back on the ``location`` declared with the action
in the net document. Parsing is pure (no connection is made here).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import ClassVar, Literal

from pydantic import Field, ValidationInfo, field_validator, model_validator

from backend.petri.document import NetDocument
from backend.petri.errors import NetError
from backend.petri.tomlfile import TomlModel, read_toml, validate_toml


@dataclass(frozen=True)
class ServerAddress:
    """A task server of the location file: name, address, shared token.

    ``url`` is the websocket URL, or for ``transport = "zenoh"`` a readable
    ``zenoh <locator>``; ``connect`` and ``zenoh_config`` are Zenoh's.
    """

    name: str
    url: str
    token: str
    transport: Literal["websocket", "zenoh"] = "websocket"
    connect: str | None = None
    zenoh_config: str | None = None


@dataclass(frozen=True)
class LocationMap:
    """Task servers and the action -> server map of one location file."""

    servers: dict[str, ServerAddress] = field(default_factory=dict)
    actions: dict[str, str] = field(default_factory=dict)

    def server_for(self, place: str, action: str, declared: str | None = None) -> str | None:
        """Server name for ``action`` of the primitive task at ``place``."""
        return self.actions.get(f"{place}/{action}") or self.actions.get(action) or declared

    def check(self, doc: NetDocument) -> None:
        """Every primitive action of ``doc`` resolves to a declared server.

        Raises:
            NetError: naming the primitive task and action that has no server.
        """
        for task in doc.interpretation.primitive_tasks:
            for action in task.actions:
                server = self.server_for(task.place, action.name, action.location)
                where = f"primitive task {task.place} action {action.name}"
                if server is None:
                    raise NetError(where, "no task server for it in the location file")
                if server not in self.servers:
                    raise NetError(where, f"task server {server!r} is not declared in [servers]")


class ServerEntry(TomlModel):
    """``[servers.NAME]``: the task server's address and its token.

    ``transport = "websocket"`` (the default) takes ``url``; ``"zenoh"``
    takes ``connect`` (a Zenoh locator) and optionally ``zenoh_config``.
    ``token_env`` names an environment variable holding the token instead
    (kept out of the file); it is read when the file is loaded.
    """

    transport: Literal["websocket", "zenoh"] = Field(
        default="websocket", description="websocket (url) or zenoh (connect)"
    )
    url: str | None = Field(default=None, description="ws:// or wss:// address of the task server")
    connect: str | None = Field(
        default=None, description="zenoh: locator of a router or peer, e.g. tcp/127.0.0.1:7447"
    )
    zenoh_config: str | None = Field(
        default=None, description="zenoh: a Zenoh configuration file (TLS/mTLS, access control)"
    )
    token_env: str | None = Field(default=None, description="variable holding the token")
    token: str | None = Field(default=None, validate_default=True, description="shared token")

    @field_validator("url", mode="before")
    @classmethod
    def _websocket(cls, url: object) -> object:
        if not isinstance(url, str) or not url.startswith(("ws://", "wss://")):
            raise ValueError("must be a ws:// or wss:// address")
        return url

    @field_validator("connect", mode="before")
    @classmethod
    def _locator(cls, connect: object) -> object:
        # Zenoh locators are <protocol>/<address>, e.g. tcp/host:port, tls/host:port.
        if not isinstance(connect, str) or "/" not in connect or connect.startswith("/"):
            raise ValueError("must be a Zenoh locator such as tcp/127.0.0.1:7447")
        return connect

    @model_validator(mode="after")
    def _address(self) -> ServerEntry:
        if self.transport == "websocket":
            if self.url is None:
                raise ValueError('url is required (or transport = "zenoh" with connect)')
            if self.connect is not None or self.zenoh_config is not None:
                raise ValueError('connect and zenoh_config need transport = "zenoh"')
        else:
            if self.connect is None:
                raise ValueError('transport = "zenoh" needs connect = "LOCATOR"')
            if self.url is not None:
                raise ValueError('url is for transport = "websocket"; zenoh takes connect')
        return self

    @field_validator("token_env")
    @classmethod
    def _set(cls, name: str | None) -> str | None:
        if name is not None and os.environ.get(name) is None:
            raise ValueError(f"environment variable {name} unset")
        return name

    @field_validator("token", mode="before")
    @classmethod
    def _token(cls, token: object, info: ValidationInfo) -> object:
        if token is None and info.data.get("token_env"):
            token = os.environ.get(info.data["token_env"])
        if not isinstance(token, str) or not token:
            raise ValueError("a non-empty token (or token_env) is required")
        return token


class LocationFile(TomlModel):
    """A whole location file: ``[servers.NAME]`` tables and ``[actions]``."""

    sections: ClassVar[str] = "[servers] and [actions]"

    servers: dict[str, ServerEntry] = Field(default_factory=dict)
    actions: dict[str, str] = Field(
        default_factory=dict,
        description="action name, or 'place/action' for one primitive task, -> server name",
    )


def parse_locations(data: Mapping[str, object], source: str = "locations") -> LocationMap:
    """Validate a parsed location file; NetError names the element."""
    file = validate_toml(LocationFile, data, source)
    for key, server in file.actions.items():
        if server not in file.servers:
            raise NetError(
                f"{source}: actions.{key}", f"server {server!r} is not declared in [servers]"
            )
    servers = {name: _address(name, entry) for name, entry in file.servers.items()}
    return LocationMap(servers, dict(file.actions))


def _address(name: str, entry: ServerEntry) -> ServerAddress:
    if entry.transport == "zenoh":
        return ServerAddress(
            name,
            f"zenoh {entry.connect}",
            entry.token or "",
            "zenoh",
            entry.connect,
            entry.zenoh_config,
        )
    return ServerAddress(name, entry.url or "", entry.token or "")


def load_locations(path: str | Path) -> LocationMap:
    """Read and validate a location file; raise NetError naming the element.

    A relative ``zenoh_config`` is relative to the location file.
    """
    locations = parse_locations(read_toml(path), str(path))
    base = Path(path).resolve().parent
    servers = {
        name: replace(addr, zenoh_config=str(base / addr.zenoh_config))
        if addr.zenoh_config is not None and not Path(addr.zenoh_config).is_absolute()
        else addr
        for name, addr in locations.servers.items()
    }
    return LocationMap(servers, locations.actions)

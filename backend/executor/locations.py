"""The location file: which PN Task Server hosts each primitive action.

Paper IV: "he/she must initially define in a file the location of the
different primitive actions and then the software will know where to direct
a request for such a service", so distribution is transparent to the net
designer. Format (TOML)::

    [servers.arm]
    url = "ws://127.0.0.1:8765"
    token = "..."              # or token_env = "RTM_ARM_TOKEN"

    [actions]
    move_fast = "arm"          # the action of that name in any primitive task
    "p_locate/blob" = "vision" # one primitive task's action (takes precedence)

An action not listed falls back on the ``location`` declared with the action
in the net document. Parsing is pure (no connection is made here).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from pydantic import Field, ValidationInfo, field_validator

from backend.petri.document import NetDocument
from backend.petri.errors import NetError
from backend.petri.tomlfile import TomlModel, read_toml, validate_toml


@dataclass(frozen=True)
class ServerAddress:
    """A task server of the location file: name, websocket URL, shared token."""

    name: str
    url: str
    token: str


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
    """``[servers.NAME]``: the task server's websocket URL and its token.

    ``token_env`` names an environment variable holding the token instead
    (kept out of the file); it is read when the file is loaded.
    """

    url: str = Field(description="ws:// or wss:// address of the task server")
    token_env: str | None = Field(default=None, description="variable holding the token")
    token: str | None = Field(default=None, validate_default=True, description="shared token")

    @field_validator("url", mode="before")
    @classmethod
    def _websocket(cls, url: object) -> object:
        if not isinstance(url, str) or not url.startswith(("ws://", "wss://")):
            raise ValueError("must be a ws:// or wss:// address")
        return url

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


def parse_locations(data: dict[str, Any], source: str = "locations") -> LocationMap:
    """Validate a parsed location file; NetError names the element."""
    file = validate_toml(LocationFile, data, source)
    for key, server in file.actions.items():
        if server not in file.servers:
            raise NetError(
                f"{source}: actions.{key}", f"server {server!r} is not declared in [servers]"
            )
    servers = {
        name: ServerAddress(name, entry.url, entry.token or "")
        for name, entry in file.servers.items()
    }
    return LocationMap(servers, dict(file.actions))


def load_locations(path: str | Path) -> LocationMap:
    """Read and validate a location file; raise NetError naming the element."""
    return parse_locations(read_toml(path), str(path))

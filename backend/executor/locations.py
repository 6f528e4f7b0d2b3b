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
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from backend.petri.document import NetDocument
from backend.petri.errors import NetError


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


def _fail(source: str, element: str, problem: str) -> NetError:
    return NetError(f"{source}: {element}", problem)


def parse_locations(data: dict[str, Any], source: str = "locations") -> LocationMap:
    """Validate a parsed location file."""
    unknown = sorted(set(data) - {"servers", "actions"})
    if unknown:
        raise _fail(source, unknown[0], "unknown section (expected [servers] and [actions])")
    servers: dict[str, ServerAddress] = {}
    raw_servers = data.get("servers", {})
    if not isinstance(raw_servers, dict):
        raise _fail(source, "servers", "must be a table of servers")
    for name, spec in raw_servers.items():
        where = f"servers.{name}"
        if not isinstance(spec, dict):
            raise _fail(source, where, "must be a table with url and token")
        extra = sorted(set(spec) - {"url", "token", "token_env"})
        if extra:
            raise _fail(source, f"{where}.{extra[0]}", "unknown key")
        url = spec.get("url")
        if not isinstance(url, str) or not url.startswith(("ws://", "wss://")):
            raise _fail(source, f"{where}.url", "must be a ws:// or wss:// address")
        token = spec.get("token")
        if token is None and "token_env" in spec:
            token = os.environ.get(str(spec["token_env"]))
            if token is None:
                raise _fail(
                    source, f"{where}.token_env", f"environment variable {spec['token_env']} unset"
                )
        if not isinstance(token, str) or not token:
            raise _fail(source, f"{where}.token", "a non-empty token (or token_env) is required")
        servers[name] = ServerAddress(name, url, token)
    actions: dict[str, str] = {}
    raw_actions = data.get("actions", {})
    if not isinstance(raw_actions, dict):
        raise _fail(source, "actions", "must be a table action = server")
    for key, server in raw_actions.items():
        if not isinstance(server, str):
            raise _fail(source, f"actions.{key}", "must name a server")
        if server not in servers:
            raise _fail(source, f"actions.{key}", f"server {server!r} is not declared in [servers]")
        actions[key] = server
    return LocationMap(servers, actions)


def load_locations(path: str | Path) -> LocationMap:
    """Read and validate a location file; raise NetError naming the element."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as err:
        raise NetError(str(p), f"cannot read file: {err.strerror}") from None
    except tomllib.TOMLDecodeError as err:
        raise NetError(str(p), f"invalid TOML: {err}") from None
    return parse_locations(data, str(p))

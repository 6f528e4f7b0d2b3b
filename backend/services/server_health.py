"""One view of the task servers and local processes of the service, for
``GET /api/servers``, ``GET /api/processes`` and the ``/ws/servers``
websocket: what a robot operator checks first when a run does not move.

Per task server of the location map: connected or not, the last heartbeat,
the protocol version it speaks, the actions it hosts and those running on
it now (from the live runs), the current problem and the last error (kept
after it is back, with its time), and how often it came back (each probe
session after the first: a restart of the server or a lost connection).
Per local process: its supervisor state, pid, exit code and output tail;
``restarts`` is 0 because the supervisor never restarts a process silently
(docs/service.md): an exit stays visible until the service restarts.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Literal

from pydantic import BaseModel, Field

from backend import __version__
from backend.services.processes import ProcessView
from backend.services.runs_health import ServerStatus

if TYPE_CHECKING:
    from backend.services.container import Services


class RunningAction(BaseModel):
    """A primitive action a live run has dispatched to the server."""

    run_id: str
    place: str
    action: str
    request_id: str
    started_at: float | None = Field(description="wall clock, once the server started it")


class ServerView(ServerStatus):
    """A task server of the location map, its health and what runs on it."""

    running: list[RunningAction] = Field(default_factory=list)
    process: ProcessView | None = Field(default=None, description="its local process, if any")


class ServiceHealth(BaseModel):
    """``GET /api/health``: the service is up, its version and, when the
    simulated Puma runs, the address of its viser 3D scene."""

    status: Literal["ok"] = "ok"
    version: str
    viser_url: str | None


class HealthMessage(BaseModel):
    """``/ws/servers``: the whole picture, on connect and on every change."""

    type: Literal["servers"] = "servers"
    t: float = Field(description="server wall clock")
    servers: list[ServerView]
    processes: list[ProcessView]


def service_health(services: Services) -> ServiceHealth:
    supervisor = services.supervisor
    return ServiceHealth(
        version=__version__, viser_url=supervisor.viser_url() if supervisor else None
    )


def processes_view(services: Services) -> list[ProcessView]:
    supervisor = services.supervisor
    return supervisor.public() if supervisor else []


def servers_view(services: Services) -> list[ServerView]:
    processes = {p.name: p for p in processes_view(services)}
    if services.health is not None:
        rows = services.health.public()
    else:
        rows = [
            ServerStatus(
                name=name,
                url=addr.url,
                connected=False,
                problem="not probed (no server event loop)",
            )
            for name, addr in sorted(services.locations().servers.items())
        ]
    running: dict[str, list[RunningAction]] = {}
    for run_id, live in list(services.runs.live.items()):
        for info in live.running():
            if info.server:
                running.setdefault(info.server, []).append(
                    RunningAction(
                        run_id=run_id,
                        place=info.place,
                        action=info.action,
                        request_id=info.request_id,
                        started_at=info.started_at,
                    )
                )
    out = [
        ServerView(**dict(row), running=running.get(row.name, []), process=processes.get(row.name))
        for row in rows
    ]
    # A local task server that is not up is out of the location map, but an
    # operator needs to see it down, not gone.
    listed = {v.name for v in out}
    for p in processes.values():
        if p.kind == "task_server" and p.name not in listed:
            why = f"its process is {p.state}" + (f": {p.message}" if p.message else "")
            out.append(
                ServerView(
                    name=p.name,
                    url=p.url or "",
                    connected=False,
                    problem=why,
                    last_error=why,
                    last_error_at=p.started_at,
                    process=p,
                )
            )
    return sorted(out, key=lambda v: v.name)


def health_message(services: Services) -> HealthMessage:
    return HealthMessage(
        t=time.time(), servers=servers_view(services), processes=processes_view(services)
    )

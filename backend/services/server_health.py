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

if TYPE_CHECKING:
    from backend.services.container import Services


class ProcessView(BaseModel):
    """A local process of the service's local-process file."""

    name: str
    kind: str
    state: str = Field(description="pending|skipped|starting|running|failed|exited|stopped")
    message: str = ""
    pid: int | None = None
    url: str | None = None
    started_at: float | None = None
    exit_code: int | None = None
    output_tail: list[str] = Field(default_factory=list)
    restarts: int = Field(default=0, description="the supervisor never restarts a process")


class RunningAction(BaseModel):
    """A primitive action a live run has dispatched to the server."""

    run_id: str
    place: str
    action: str
    request_id: str
    started_at: float | None = Field(description="wall clock, once the server started it")


class ServerView(BaseModel):
    """A task server of the location map and its health."""

    name: str
    url: str
    connected: bool
    last_heartbeat: float | None = None
    problem: str | None = Field(default=None, description="why it is not connected now")
    actions: list[str] = Field(default_factory=list, description="the actions it hosts")
    protocol_version: int | None = None
    connected_since: float | None = None
    reconnects: int = Field(default=0, description="probe sessions after the first")
    last_error: str | None = None
    last_error_at: float | None = None
    running: list[RunningAction] = Field(default_factory=list)
    process: ProcessView | None = Field(default=None, description="its local process, if any")


class HealthMessage(BaseModel):
    """``/ws/servers``: the whole picture, on connect and on every change."""

    type: Literal["servers"] = "servers"
    t: float = Field(description="server wall clock")
    servers: list[ServerView]
    processes: list[ProcessView]


def processes_view(services: Services) -> list[ProcessView]:
    supervisor = services.supervisor
    return [ProcessView.model_validate(p) for p in (supervisor.public() if supervisor else [])]


def servers_view(services: Services) -> list[ServerView]:
    processes = {p.name: p for p in processes_view(services)}
    if services.health is not None:
        rows = services.health.public()
    else:
        rows = [
            {
                "name": name,
                "url": addr.url,
                "connected": False,
                "problem": "not probed (no server event loop)",
            }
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
        ServerView(**row, running=running.get(row["name"], []), process=processes.get(row["name"]))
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

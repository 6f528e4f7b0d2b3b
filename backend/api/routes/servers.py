"""Task servers with their health, and the local processes of the service."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from backend.api.deps import ServicesDep

router = APIRouter(prefix="/api", tags=["servers"])


@router.get("/servers")
def list_servers(services: ServicesDep) -> list[dict[str, Any]]:
    """name, url, connected, last_heartbeat (and the local process, if any)."""
    local = {p["name"]: p for p in (services.supervisor.public() if services.supervisor else [])}
    if services.health is not None:
        rows = services.health.public()
    else:
        rows = [
            {
                "name": name,
                "url": addr.url,
                "connected": False,
                "last_heartbeat": None,
                "problem": "not probed (no server event loop)",
                "actions": [],
            }
            for name, addr in sorted(services.locations().servers.items())
        ]
    for row in rows:
        row["process"] = local.get(row["name"])
    return rows


@router.get("/processes")
def list_processes(services: ServicesDep) -> list[dict[str, Any]]:
    """The local processes of the service's local-process file and their state."""
    return services.supervisor.public() if services.supervisor else []

"""Liveness of the service."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from backend import __version__
from backend.api.deps import ServicesDep

router = APIRouter(prefix="/api", tags=["health"])


@router.get("/health")
def health(services: ServicesDep) -> dict[str, Any]:
    """``{"status": "ok"}`` plus the version and, when the simulated Puma
    runs, the address of its viser 3D scene."""
    supervisor = services.supervisor
    return {
        "status": "ok",
        "version": __version__,
        "viser_url": supervisor.viser_url() if supervisor else None,
    }

"""Liveness of the service."""

from __future__ import annotations

from fastapi import APIRouter

from backend.api.deps import ServicesDep
from backend.services.server_health import ServiceHealth, service_health

router = APIRouter(prefix="/api", tags=["health"])


@router.get("/health")
def health(services: ServicesDep) -> ServiceHealth:
    """``{"status": "ok"}`` plus the version and, when the simulated Puma
    runs, the address of its viser 3D scene."""
    return service_health(services)

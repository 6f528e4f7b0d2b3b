"""Orchestration: the only place that wires the layers together."""

from backend.services.container import Services
from backend.services.errors import (
    Failed,
    Refused,
    ServiceError,
    StateConflict,
    TimedOut,
    Unavailable,
)
from backend.services.settings import Settings, load_settings
from backend.store import NetRecord, NotFound, RevisionConflict, StoreError

__all__ = [
    "Failed",
    "NetRecord",
    "NotFound",
    "Refused",
    "RevisionConflict",
    "ServiceError",
    "Services",
    "Settings",
    "StateConflict",
    "StoreError",
    "TimedOut",
    "Unavailable",
    "load_settings",
]

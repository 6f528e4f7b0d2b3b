"""Orchestration: the only place that wires the layers together."""

from backend.services.api_errors import ApiError
from backend.services.container import Services
from backend.services.settings import Settings, load_settings
from backend.store import NetRecord, NotFound, RevisionConflict, StoreError

__all__ = [
    "ApiError",
    "NetRecord",
    "NotFound",
    "RevisionConflict",
    "Services",
    "Settings",
    "StoreError",
    "load_settings",
]

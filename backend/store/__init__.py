"""Persistent store (SQLite, WAL): nets with revisions, runs, records, learned estimates."""

from backend.store.db import (
    NetRecord,
    NotFound,
    RevisionConflict,
    RevisionRow,
    RunRow,
    Store,
    StoreError,
)
from backend.store.series import SeriesRow, SeriesTable

__all__ = [
    "NetRecord",
    "NotFound",
    "RevisionConflict",
    "RevisionRow",
    "RunRow",
    "SeriesRow",
    "SeriesTable",
    "Store",
    "StoreError",
]

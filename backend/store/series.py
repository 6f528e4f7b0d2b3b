"""Series of runs in the store: one row per series, in the same SQLite file
and transactions as the runs, so a series survives a restart like a run.

A series row keeps what its driver needs to go on after a restart: the net,
how many runs, the run options, its state and the ids of the runs it made
so far, in order.
"""

from __future__ import annotations

import json
import sqlite3
import uuid
from dataclasses import dataclass

from pydantic import JsonValue

from backend.store.db import NotFound, Store

_SCHEMA = """
CREATE TABLE IF NOT EXISTS series (
    id TEXT PRIMARY KEY,
    net_id TEXT NOT NULL,
    state TEXT NOT NULL,
    total INTEGER NOT NULL,
    options TEXT NOT NULL,
    run_ids TEXT NOT NULL,
    message TEXT,
    created_at REAL NOT NULL,
    updated_at REAL NOT NULL
);
CREATE INDEX IF NOT EXISTS series_by_net ON series(net_id, created_at);
"""


@dataclass(frozen=True)
class SeriesRow:
    id: str
    net_id: str
    state: str
    total: int
    options: dict[str, JsonValue]
    run_ids: list[str]
    message: str | None
    created_at: float
    updated_at: float


class SeriesTable:
    """The ``series`` table of a :class:`~backend.store.Store` (created on first use)."""

    def __init__(self, store: Store) -> None:
        self.store = store
        with store.transaction() as c:  # not executescript: it would COMMIT first
            for stmt in filter(None, (s.strip() for s in _SCHEMA.split(";"))):
                c.execute(stmt)

    def create(self, net_id: str, total: int, options: dict[str, JsonValue]) -> SeriesRow:
        now = self.store._clock()
        ident = "s" + uuid.uuid4().hex[:11]
        with self.store.transaction() as c:
            c.execute(
                "INSERT INTO series(id, net_id, state, total, options, run_ids, message, created_at, updated_at) "
                "VALUES (?, ?, 'running', ?, ?, '[]', NULL, ?, ?)",
                (ident, net_id, total, json.dumps(options), now, now),
            )
        return self.get(ident)

    def get(self, series_id: str) -> SeriesRow:
        rows = self.store._query("SELECT * FROM series WHERE id = ?", (series_id,))
        if not rows:
            raise NotFound("series", series_id)
        return _row(rows[0])

    def list(self, net_id: str | None = None, state: str | None = None) -> list[SeriesRow]:
        sql, args = "SELECT * FROM series", []
        where = []
        if net_id is not None:
            where.append("net_id = ?")
            args.append(net_id)
        if state is not None:
            where.append("state = ?")
            args.append(state)
        if where:
            sql += " WHERE " + " AND ".join(where)
        return [_row(r) for r in self.store._query(sql + " ORDER BY created_at", tuple(args))]

    def add_run(self, series_id: str, run_id: str) -> SeriesRow:
        with self.store.transaction() as c:
            row = c.execute("SELECT run_ids FROM series WHERE id = ?", (series_id,)).fetchone()
            if row is None:
                raise NotFound("series", series_id)
            ids = [*json.loads(row["run_ids"]), run_id]
            c.execute(
                "UPDATE series SET run_ids = ?, updated_at = ? WHERE id = ?",
                (json.dumps(ids), self.store._clock(), series_id),
            )
        return self.get(series_id)

    def set_state(self, series_id: str, state: str, message: str | None = None) -> SeriesRow:
        with self.store.transaction() as c:
            n = c.execute(
                "UPDATE series SET state = ?, message = ?, updated_at = ? WHERE id = ?",
                (state, message, self.store._clock(), series_id),
            ).rowcount
            if n == 0:
                raise NotFound("series", series_id)
        return self.get(series_id)


def _row(r: sqlite3.Row) -> SeriesRow:
    return SeriesRow(
        id=r["id"],
        net_id=r["net_id"],
        state=r["state"],
        total=int(r["total"]),
        options=json.loads(r["options"]),
        run_ids=json.loads(r["run_ids"]),
        message=r["message"],
        created_at=float(r["created_at"]),
        updated_at=float(r["updated_at"]),
    )

"""The SQLite store: nets with revisions, runs, the append-only run record
stream, learned estimates. One file, WAL journal, every write a transaction.

Durability: in WAL mode with ``synchronous=NORMAL`` a committed transaction
is in the write-ahead log in the operating system's cache before ``commit``
returns, so a ``kill -9`` of the server loses nothing that was acknowledged
(a power cut could lose the last transactions; ``synchronous=FULL`` closes
that gap at the price of an fsync per commit, set by ``durable_fsync``).
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
import uuid
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, fields
from pathlib import Path
from typing import TypeVar

from pydantic import JsonValue

from backend.petri.limits import check_scalar_values

SCHEMA_VERSION = 1

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS nets (
    id TEXT PRIMARY KEY,
    name TEXT NOT NULL,
    revision INTEGER NOT NULL,
    created_at REAL NOT NULL,
    updated_at REAL NOT NULL,
    source TEXT NOT NULL DEFAULT ''
);
CREATE TABLE IF NOT EXISTS net_revisions (
    net_id TEXT NOT NULL REFERENCES nets(id) ON DELETE CASCADE,
    revision INTEGER NOT NULL,
    document TEXT NOT NULL,
    saved_at REAL NOT NULL,
    note TEXT NOT NULL DEFAULT '',
    PRIMARY KEY (net_id, revision)
);
CREATE TABLE IF NOT EXISTS runs (
    id TEXT PRIMARY KEY,
    net_id TEXT NOT NULL,
    net_revision INTEGER NOT NULL,
    state TEXT NOT NULL,
    created_at REAL NOT NULL,
    updated_at REAL NOT NULL,
    last_seq INTEGER NOT NULL DEFAULT 0,
    marking TEXT NOT NULL DEFAULT '{}',
    options TEXT NOT NULL DEFAULT '{}'
);
CREATE TABLE IF NOT EXISTS run_records (
    run_id TEXT NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
    seq INTEGER NOT NULL,
    type TEXT NOT NULL,
    record TEXT NOT NULL,
    PRIMARY KEY (run_id, seq)
);
CREATE TABLE IF NOT EXISTS learned (
    net_id TEXT NOT NULL,
    task TEXT NOT NULL,
    state TEXT NOT NULL,
    updated_at REAL NOT NULL,
    PRIMARY KEY (net_id, task)
);
"""

_SAVE_LEARNED = (
    "INSERT INTO learned(net_id, task, state, updated_at) VALUES (?, ?, ?, ?) "
    "ON CONFLICT(net_id, task) DO UPDATE SET state = excluded.state, "
    "updated_at = excluded.updated_at"
)
"""Write (net id, task, state JSON, time), replacing the task's row."""


class StoreError(Exception):
    """Base of the store's errors."""


class NotFound(StoreError):
    def __init__(self, kind: str, ident: str) -> None:
        self.kind = kind
        self.ident = ident
        super().__init__(f"{kind} {ident!r} not found")


class RevisionConflict(StoreError):
    def __init__(self, net_id: str, base: int, current: int) -> None:
        self.net_id = net_id
        self.base = base
        self.current = current
        super().__init__(
            f"net {net_id!r}: update based on revision {base}, but the current revision is {current}"
        )


@dataclass(frozen=True)
class NetRecord:
    """A net at one revision; ``document`` is the net document's JSON
    (docs/net.schema.json), validated by the services before it was written."""

    id: str
    name: str
    revision: int
    created_at: float
    updated_at: float
    document: dict[str, JsonValue]


@dataclass(frozen=True)
class RevisionRow:
    """One saved revision of a net, without its document."""

    revision: int
    saved_at: float
    note: str
    name: str


@dataclass(frozen=True)
class RunRow:
    id: str
    net_id: str
    net_revision: int
    state: str
    created_at: float
    updated_at: float
    last_seq: int
    marking: dict[str, int]
    options: dict[str, JsonValue]
    """The services' run options as JSON (their model is the services')."""


class Store:
    """Thread-safe access to one SQLite database file (one connection, one lock)."""

    def __init__(self, path: str | Path, durable_fsync: bool = False, clock=time.time) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._clock = clock
        self._lock = threading.RLock()
        self._conn = sqlite3.connect(
            self.path, check_same_thread=False, isolation_level=None, timeout=30
        )
        self._conn.row_factory = sqlite3.Row
        self._conn.execute("PRAGMA journal_mode=WAL")
        self._conn.execute(f"PRAGMA synchronous={'FULL' if durable_fsync else 'NORMAL'}")
        self._conn.execute("PRAGMA foreign_keys=ON")
        self._conn.executescript(_SCHEMA)
        with self.transaction() as c:
            c.execute(
                "INSERT OR IGNORE INTO meta(key, value) VALUES ('schema_version', ?)",
                (str(SCHEMA_VERSION),),
            )

    def close(self) -> None:
        with self._lock:
            self._conn.close()

    @contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        """BEGIN IMMEDIATE ... COMMIT, or ROLLBACK on any exception."""
        with self._lock:
            self._conn.execute("BEGIN IMMEDIATE")
            try:
                yield self._conn
            except BaseException:
                self._conn.execute("ROLLBACK")
                raise
            self._conn.execute("COMMIT")

    def _query(
        self, sql: str, args: tuple[str | int | float | None, ...] = ()
    ) -> list[sqlite3.Row]:
        with self._lock:
            return self._conn.execute(sql, args).fetchall()

    def meta(self, key: str) -> str | None:
        rows = self._query("SELECT value FROM meta WHERE key = ?", (key,))
        return rows[0]["value"] if rows else None

    def set_meta(self, key: str, value: str) -> None:
        with self.transaction() as c:
            c.execute(
                "INSERT INTO meta(key, value) VALUES (?, ?) ON CONFLICT(key) DO UPDATE SET value = excluded.value",
                (key, value),
            )

    # ---- nets ---------------------------------------------------------------

    def create_net(
        self, document: dict[str, JsonValue], net_id: str | None = None, note: str = "created"
    ) -> NetRecord:
        now = self._clock()
        ident = net_id or uuid.uuid4().hex[:12]
        name = str(document.get("name") or ident)
        _storable(ident, "net id")
        _storable(name, "name")
        text = json.dumps(document, sort_keys=True)
        with self.transaction() as c:
            if c.execute("SELECT 1 FROM nets WHERE id = ?", (ident,)).fetchone():
                raise StoreError(f"net {ident!r} already exists")
            c.execute(
                "INSERT INTO nets(id, name, revision, created_at, updated_at) VALUES (?, ?, 1, ?, ?)",
                (ident, name, now, now),
            )
            c.execute(
                "INSERT INTO net_revisions(net_id, revision, document, saved_at, note) VALUES (?, 1, ?, ?, ?)",
                (ident, text, now, note),
            )
        return NetRecord(ident, name, 1, now, now, document)

    def list_nets(self) -> list[NetRecord]:
        rows = self._query(
            "SELECT n.*, r.document FROM nets n JOIN net_revisions r "
            "ON r.net_id = n.id AND r.revision = n.revision ORDER BY n.created_at, n.id"
        )
        return [_from_row(NetRecord, row, "document") for row in rows]

    def get_net(self, net_id: str, revision: int | None = None) -> NetRecord:
        rows = self._query("SELECT * FROM nets WHERE id = ?", (net_id,))
        if not rows:
            raise NotFound("net", net_id)
        head = rows[0]
        rev = head["revision"] if revision is None else revision
        docs = self._query(
            "SELECT document, saved_at FROM net_revisions WHERE net_id = ? AND revision = ?",
            (net_id, rev),
        )
        if not docs:
            raise NotFound("revision", f"{net_id}@{rev}")
        doc = json.loads(docs[0]["document"])
        return NetRecord(
            head["id"],
            str(doc.get("name") or head["name"]),
            rev,
            head["created_at"],
            head["updated_at"] if revision is None else docs[0]["saved_at"],
            doc,
        )

    def update_net(
        self, net_id: str, base_revision: int, document: dict[str, JsonValue], note: str = "saved"
    ) -> NetRecord:
        now = self._clock()
        text = json.dumps(document, sort_keys=True)
        with self.transaction() as c:
            row = c.execute(
                "SELECT revision, created_at FROM nets WHERE id = ?", (net_id,)
            ).fetchone()
            if row is None:
                raise NotFound("net", net_id)
            if row["revision"] != base_revision:
                raise RevisionConflict(net_id, base_revision, row["revision"])
            rev = row["revision"] + 1
            name = str(document.get("name") or net_id)
            _storable(name, "name")
            c.execute(
                "UPDATE nets SET revision = ?, updated_at = ?, name = ? WHERE id = ?",
                (rev, now, name, net_id),
            )
            c.execute(
                "INSERT INTO net_revisions(net_id, revision, document, saved_at, note) VALUES (?, ?, ?, ?, ?)",
                (net_id, rev, text, now, note),
            )
        return NetRecord(net_id, name, rev, row["created_at"], now, document)

    def delete_net(self, net_id: str) -> None:
        with self.transaction() as c:
            if c.execute("DELETE FROM nets WHERE id = ?", (net_id,)).rowcount == 0:
                raise NotFound("net", net_id)
            c.execute("DELETE FROM learned WHERE net_id = ?", (net_id,))

    def history(self, net_id: str) -> list[RevisionRow]:
        self.get_net(net_id)
        rows = self._query(
            "SELECT revision, saved_at, note, document FROM net_revisions WHERE net_id = ? ORDER BY revision",
            (net_id,),
        )
        return [
            RevisionRow(
                r["revision"], r["saved_at"], r["note"], json.loads(r["document"]).get("name", "")
            )
            for r in rows
        ]

    def restore(self, net_id: str, revision: int) -> NetRecord:
        """A restore is a new revision whose document is the old one."""
        old = self.get_net(net_id, revision)
        head = self.get_net(net_id)
        return self.update_net(
            net_id, head.revision, old.document, note=f"restored revision {revision}"
        )

    # ---- runs -----------------------------------------------------------------

    def create_run(
        self,
        net_id: str,
        net_revision: int,
        marking: dict[str, int],
        options: dict[str, JsonValue],
    ) -> RunRow:
        now = self._clock()
        ident = uuid.uuid4().hex[:12]
        with self.transaction() as c:
            c.execute(
                "INSERT INTO runs(id, net_id, net_revision, state, created_at, updated_at, last_seq, marking, options) "
                "VALUES (?, ?, ?, 'created', ?, ?, 0, ?, ?)",
                (ident, net_id, net_revision, now, now, json.dumps(marking), json.dumps(options)),
            )
        return self.get_run(ident)

    def get_run(self, run_id: str) -> RunRow:
        rows = self._query("SELECT * FROM runs WHERE id = ?", (run_id,))
        if not rows:
            raise NotFound("run", run_id)
        return _from_row(RunRow, rows[0], "marking", "options")

    def list_runs(self, net_id: str | None = None) -> list[RunRow]:
        if net_id is None:
            rows = self._query("SELECT * FROM runs ORDER BY created_at")
        else:
            rows = self._query("SELECT * FROM runs WHERE net_id = ? ORDER BY created_at", (net_id,))
        return [_from_row(RunRow, r, "marking", "options") for r in rows]

    def move_run_state(self, run_id: str, state: str, allowed_from: tuple[str, ...]) -> str:
        """Write ``state`` only if the run's state is one of ``allowed_from``
        (one conditional UPDATE, so racing writers cannot both move it);
        return the state found, the move happened when it is in ``allowed_from``.
        The lifecycle table that gives ``allowed_from`` is the services'
        (``backend/services/runs_state.py``)."""
        marks = ",".join("?" for _ in allowed_from) or "NULL"
        with self.transaction() as c:
            row = c.execute("SELECT state FROM runs WHERE id = ?", (run_id,)).fetchone()
            if row is None:
                raise NotFound("run", run_id)
            c.execute(
                f"UPDATE runs SET state = ?, updated_at = ? WHERE id = ? AND state IN ({marks})",
                (state, self._clock(), run_id, *allowed_from),
            )
            return str(row["state"])

    def set_run_options(self, run_id: str, options: dict[str, JsonValue]) -> None:
        with self.transaction() as c:
            if (
                c.execute(
                    "UPDATE runs SET options = ?, updated_at = ? WHERE id = ?",
                    (json.dumps(options), self._clock(), run_id),
                ).rowcount
                == 0
            ):
                raise NotFound("run", run_id)

    def interrupt_active_runs(self, active: tuple[str, ...] = ("running", "paused")) -> list[str]:
        """After a restart: runs left running or paused by a dead server become
        ``interrupted`` (their marking and records are kept as they are)."""
        marks = ",".join("?" for _ in active)
        with self.transaction() as c:
            ids = [
                r["id"] for r in c.execute(f"SELECT id FROM runs WHERE state IN ({marks})", active)
            ]
            c.execute(
                f"UPDATE runs SET state = 'interrupted', updated_at = ? WHERE state IN ({marks})",
                (self._clock(), *active),
            )
        return ids

    def append_records(
        self,
        run_id: str,
        records: Sequence[Mapping[str, JsonValue]],
        marking: Mapping[str, int] | None,
        *,
        learned: Sequence[tuple[str, str, Mapping[str, JsonValue]]] | None = None,
        state: str | None = None,
        state_from: tuple[str, ...] = (),
    ) -> str | None:
        """Append records (each with a strictly increasing ``seq``) and the
        marking after them, in one transaction; with ``learned`` (net id,
        task, state) rows and a new run ``state`` in the same transaction,
        written only from one of ``state_from`` (as :meth:`move_run_state`).

        Returns:
            The run's state before, when a ``state`` was given.
        """
        if not records and not learned and state is None:
            return None
        found: str | None = None
        with self.transaction() as c:
            if learned:
                now = self._clock()
                c.executemany(_SAVE_LEARNED, [(n, t, json.dumps(st), now) for n, t, st in learned])
            if state is not None:
                row = c.execute("SELECT state FROM runs WHERE id = ?", (run_id,)).fetchone()
                if row is None:
                    raise NotFound("run", run_id)
                found = str(row["state"])
                marks = ",".join("?" for _ in state_from) or "NULL"
                c.execute(
                    f"UPDATE runs SET state = ?, updated_at = ? WHERE id = ? AND state IN ({marks})",
                    (state, self._clock(), run_id, *state_from),
                )
            if not records:
                return found
            row = c.execute("SELECT last_seq FROM runs WHERE id = ?", (run_id,)).fetchone()
            if row is None:
                raise NotFound("run", run_id)
            last = row["last_seq"]
            for rec in records:
                seq = int(rec["seq"])
                if seq <= last:
                    raise StoreError(f"run {run_id!r}: record seq {seq} is not after {last}")
                last = seq
            c.executemany(
                "INSERT INTO run_records(run_id, seq, type, record) VALUES (?, ?, ?, ?)",
                [(run_id, int(r["seq"]), str(r.get("type", "")), json.dumps(r)) for r in records],
            )
            if marking is None:
                c.execute(
                    "UPDATE runs SET last_seq = ?, updated_at = ? WHERE id = ?",
                    (last, self._clock(), run_id),
                )
            else:
                c.execute(
                    "UPDATE runs SET last_seq = ?, marking = ?, updated_at = ? WHERE id = ?",
                    (last, json.dumps(marking), self._clock(), run_id),
                )
        return found

    def records(
        self, run_id: str, after: int = 0, limit: int = 1000, upto: int | None = None
    ) -> list[dict[str, JsonValue]]:
        """Records (the JSON of the executor's record models) with ``after < seq`` (and ``seq <= upto``), in order, at most ``limit``."""
        self.get_run(run_id)
        rows = self._query(
            "SELECT record FROM run_records WHERE run_id = ? AND seq > ? AND seq <= ? "
            "ORDER BY seq LIMIT ?",
            (run_id, after, (1 << 62) if upto is None else upto, limit),
        )
        return [json.loads(r["record"]) for r in rows]

    # ---- learned estimates ----------------------------------------------------

    def save_learned(self, net_id: str, task: str, state: Mapping[str, JsonValue]) -> None:
        with self.transaction() as c:
            c.execute(_SAVE_LEARNED, (net_id, task, json.dumps(state), self._clock()))

    def learned(self, net_id: str) -> dict[str, dict[str, JsonValue]]:
        """Task -> the learner state saved for it (the learning package's
        ``TaskState`` JSON)."""
        rows = self._query("SELECT task, state FROM learned WHERE net_id = ?", (net_id,))
        return {r["task"]: json.loads(r["state"]) for r in rows}


Row = TypeVar("Row", NetRecord, RunRow)


def _from_row(cls: type[Row], row: sqlite3.Row, *json_columns: str) -> Row:
    """The row dataclass ``cls`` from the columns of its fields' names, the
    ``json_columns`` decoded (the others are SQLite scalars as they are)."""
    return cls(
        **{
            f.name: json.loads(row[f.name]) if f.name in json_columns else row[f.name]
            for f in fields(cls)
        }
    )


def _storable(text: str, element: str) -> None:
    """SQLite keeps text as UTF-8: a lone surrogate (which has no UTF-8 form)
    is refused naming the element (a NetError, a 4xx), never a
    UnicodeEncodeError from the driver. The JSON columns are ASCII-escaped."""
    check_scalar_values(text, element)

"""Exports of stored runs: XES and CSV event logs, MCAP recordings.

Records are read from the store in pages of ``PAGE`` and turned into text or
bytes as they are read, so an export of any length streams in constant
memory (docs/service.md). A live run is exported up to its last record at
the time of the request. The net-level log is paged by runs (``offset``,
``limit``), one trace per run, the oldest run first.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from pydantic import JsonValue

from backend.export import (
    LogEvent,
    TraceInfo,
    csv_stream,
    log_events,
    mcap_stream,
    read_trace,
    xes_stream,
)
from backend.petri.document import NetDocument
from backend.petri.errors import NetError
from backend.services.runs import RunManager
from backend.store import RunRow

PAGE = 5_000
ROBOT_TRACE = "puma-trace.jsonl"
"""The Puma driver's trace in the data directory (``--trace {data}/puma-trace.jsonl``)."""

LogFormat = Literal["xes", "csv"]
RunFormat = Literal["xes", "csv", "mcap"]

MEDIA_TYPES = {
    "xes": "application/xml",
    "csv": "text/csv; charset=utf-8",
    "mcap": "application/octet-stream",
}


@dataclass(frozen=True)
class Export:
    """A streamed export: what to send and under which name."""

    media_type: str
    filename: str
    chunks: Iterator[bytes]
    next_offset: int | None = None


def _encoded(chunks: Iterator[str]) -> Iterator[bytes]:
    for c in chunks:
        yield c.encode("utf-8")


class RunExports:
    """Exports of the runs a :class:`RunManager` holds.

    Args:
        runs: the run manager (its store, its net documents).
        robot_trace: the Puma driver's trace file; when it exists, MCAP
            recordings carry the joint states and task frames of the run's
            time span.
    """

    def __init__(self, runs: RunManager, robot_trace: Path | None = None) -> None:
        self.runs = runs
        self.store = runs.store
        self.robot_trace = robot_trace

    def _records(self, row: RunRow) -> Iterator[dict[str, JsonValue]]:
        upto, after = row.last_seq, 0
        while after < upto:
            page = self.runs.stored_records(row.id, after=after, limit=PAGE, upto=upto)
            if not page:
                return
            yield from page
            after = page[-1]["seq"]

    def _info(self, row: RunRow) -> TraceInfo:
        doc = self.runs.document(row.net_id, row.net_revision)
        return TraceInfo(
            run_id=row.id,
            net=doc.name or row.net_id,
            seed=row.options.get("seed"),
            policy=row.options.get("policy"),
            origin_unix_s=row.created_at,
        )

    def _trace(self, row: RunRow) -> tuple[TraceInfo, Iterator[LogEvent]]:
        info = self._info(row)
        return info, log_events(self._records(row), info.origin_unix_s)

    def _row(self, run_id: str) -> RunRow:
        self.runs.flush(run_id)  # a live run's pending records are written first
        return self.store.get_run(run_id)

    def run(self, run_id: str, fmt: RunFormat) -> Export:
        """One run as an XES log (one trace), CSV rows or an MCAP recording."""
        row = self._row(run_id)
        name = f"run-{row.id}.{fmt}"
        if fmt == "xes":
            return Export(MEDIA_TYPES[fmt], name, _encoded(xes_stream([self._trace(row)])))
        if fmt == "csv":
            return Export(MEDIA_TYPES[fmt], name, _encoded(csv_stream([self._trace(row)])))
        doc = self.runs.document(row.net_id, row.net_revision)
        return Export(MEDIA_TYPES[fmt], name, self._mcap(row, doc))

    def _mcap(self, row: RunRow, doc: NetDocument) -> Iterator[bytes]:
        first = self.runs.stored_records(row.id, after=0, limit=1)
        origin = row.created_at
        if first and first[0].get("t_unix_origin") is not None:
            origin = first[0]["t_unix_origin"]
        robot = None
        if self.robot_trace is not None and any(True for _ in _window(self.robot_trace, origin)):
            robot = read_trace(self.robot_trace, origin)
        yield from mcap_stream(self._records(row), doc, row.created_at, robot)

    def net(self, net_id: str, fmt: LogFormat, offset: int = 0, limit: int = 100) -> Export:
        """The runs of a net, oldest first, ``limit`` of them from ``offset``:
        one trace per run; ``next_offset`` when more runs follow."""
        self.store.get_net(net_id)  # NotFound for an unknown net
        if limit < 1:
            raise NetError("limit", "must be at least 1")
        rows = self.store.list_runs(net_id)
        page = rows[offset : offset + limit]
        for row in page:
            self.runs.flush(row.id)
        page = [self.store.get_run(r.id) for r in page]
        more = offset + limit < len(rows)
        traces = (self._trace(row) for row in page)
        stream = xes_stream(traces) if fmt == "xes" else csv_stream(traces)
        return Export(
            MEDIA_TYPES[fmt],
            f"net-{net_id}-runs-{offset}.{fmt}",
            _encoded(stream),
            offset + limit if more else None,
        )


def _window(path: Path, start_unix_s: float) -> Iterator[None]:
    for _ in read_trace(path, start_unix_s):
        yield None
        return

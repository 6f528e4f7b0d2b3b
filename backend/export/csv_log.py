"""CSV event logs: the rows of the XES export, one line per log event.

Columns (``CSV_COLUMNS``): ``case`` (the run id, XES trace concept:name),
``seq``, ``kind``, ``activity`` (concept:name), ``lifecycle``,
``timestamp`` (ISO 8601, UTC), ``t_s``, ``resource``, ``place``,
``transition``, ``request_id``, ``outcome``, ``cost``, ``delta``,
``selection``, ``why``, ``seed``, ``policy``. Empty cells are absent
values. pm4py, Disco and pandas read it with case/activity/timestamp mapped
to ``case``/``activity``/``timestamp``.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable, Iterator

from backend.export.events import LogEvent, TraceInfo, iso_timestamp

CSV_COLUMNS = (
    "case",
    "seq",
    "kind",
    "activity",
    "lifecycle",
    "timestamp",
    "t_s",
    "resource",
    "place",
    "transition",
    "request_id",
    "outcome",
    "cost",
    "delta",
    "selection",
    "why",
    "seed",
    "policy",
)


def _cell(value: object) -> object:
    return "" if value is None else value


def csv_stream(
    traces: Iterable[tuple[TraceInfo, Iterable[LogEvent]]], batch: int = 512
) -> Iterator[str]:
    """The CSV log of ``traces`` (header first) as text chunks."""
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    out.writerow(CSV_COLUMNS)
    rows = 0
    for info, events in traces:
        seed, policy = _cell(info.seed), _cell(info.policy)
        for e in events:
            out.writerow(
                (
                    info.run_id,
                    e.seq,
                    e.kind,
                    e.name,
                    e.lifecycle,
                    iso_timestamp(e.unix_s),
                    repr(e.t_s),
                    _cell(e.resource),
                    _cell(e.place),
                    _cell(e.transition),
                    _cell(e.request_id),
                    _cell(e.outcome),
                    "" if e.cost is None else repr(e.cost),
                    _cell(e.delta),
                    _cell(e.selection),
                    _cell(e.why),
                    seed,
                    policy,
                )
            )
            rows += 1
            if rows >= batch:
                yield buf.getvalue()
                buf.seek(0)
                buf.truncate()
                rows = 0
    yield buf.getvalue()

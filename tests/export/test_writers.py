"""The export writers on their own: the MCAP file read back (CRCs checked)
by the ``mcap`` package, streaming without reading ahead, the XES reader's
errors, and the doctests (timestamps, quaternions, fitness)."""

from __future__ import annotations

import doctest
import io
import json
from collections import Counter
from collections.abc import Iterator
from typing import Any

import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

from backend.analysis import conformance
from backend.export import McapWriter, TraceInfo, log_events, read_xes, recording, xes_stream
from backend.export import events as events_module
from backend.petri.errors import NetError


@pytest.mark.parametrize("module", [events_module, recording, conformance])
def test_doctests(module: Any) -> None:
    result = doctest.testmod(module)
    assert result.attempted > 0 and result.failed == 0


def test_an_mcap_file_reads_back_with_every_message_and_valid_crcs() -> None:
    w = McapWriter(chunk_bytes=300)  # many chunks, so the chunk index is used
    schema = w.schema("s", "jsonschema", b'{"type": "object"}')
    a, b = w.channel("/a", schema), w.channel("/b", schema)
    for i in range(200):
        w.message(a, 1_000 + 10 * i, json.dumps({"i": i}).encode())
        if i % 3 == 0:
            w.message(b, 1_005 + 10 * i, b'{"j": 1}')
    data = w.take() + w.finish()
    summary = make_reader(io.BytesIO(data)).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.channel_message_counts == {a: 200, b: 67}
    assert len(summary.chunk_indexes) == summary.statistics.chunk_count > 10
    got = [
        (ch.topic, json.loads(m.data)) for _, ch, m in make_reader(io.BytesIO(data)).iter_messages()
    ]
    assert Counter(t for t, _ in got) == {"/a": 200, "/b": 67}
    assert [d["i"] for t, d in got if t == "/a"] == list(range(200))
    # every record parses and every CRC (chunks, summary) is checked
    records = list(StreamReader(io.BytesIO(data), validate_crcs=True).records)
    assert type(records[-1]).__name__ == "Footer"


def _records(n: int, seen: list[int]) -> Iterator[dict[str, Any]]:
    yield {"seq": 1, "t": 0.0, "type": "run_started", "t_unix_origin": 10.0, "marking": {}}
    for k in range(n):
        seen.append(k)
        yield {"seq": k + 2, "t": k * 0.1, "type": "fired", "transition": "t"}


def test_the_xes_writer_streams_without_reading_ahead() -> None:
    seen: list[int] = []
    info = TraceInfo(run_id="r")
    chunks = xes_stream([(info, log_events(_records(100_000, seen)))], batch=100)
    next(chunks)  # the header
    next(chunks)  # the first batch of events
    assert len(seen) <= 101


def test_xes_reader_names_what_is_wrong() -> None:
    with pytest.raises(NetError, match=r"not well-formed XML at line 1"):
        list(read_xes(io.BytesIO(b"<log><trace>")))
    with pytest.raises(NetError, match=r"root element is <html>"):
        list(read_xes(io.BytesIO(b"<html/>")))
    [t] = list(
        read_xes(
            io.BytesIO(
                b'<log xmlns="http://www.xes-standard.org/"><trace>'
                b'<string key="concept:name" value="c1"/>'
                b'<event><string key="concept:name" value="a"/><int key="n" value="3"/>'
                b'<boolean key="b" value="true"/></event></trace></log>'
            )
        )
    )
    assert t.name == "c1" and t.events[0].name == "a"
    assert t.events[0].attributes == {"concept:name": "a", "n": 3, "b": True}

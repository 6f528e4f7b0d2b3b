"""A streaming MCAP writer, from the MCAP format specification (mcap.dev/spec).

The file is ``<magic><Header><data section><summary><summary offsets><Footer><magic>``:
messages go into uncompressed Chunks (about ``chunk_bytes`` each), every
chunk is followed by one Message Index per channel, and the summary holds
the Schemas, Channels, Statistics and Chunk Indexes, so Foxglove can seek
without reading the whole file. Integers are little-endian; strings and
byte arrays carry a uint32 length (chunk records a uint64). Only what has
not been handed out yet is kept: a chunk's bytes and the summary's indexes.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator

MAGIC = b"\x89MCAP0\r\n"

OP_HEADER = 0x01
OP_FOOTER = 0x02
OP_SCHEMA = 0x03
OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_MESSAGE_INDEX = 0x07
OP_CHUNK_INDEX = 0x08
OP_STATISTICS = 0x0B
OP_SUMMARY_OFFSET = 0x0E
OP_DATA_END = 0x0F

_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode, length, channel, sequence, log, publish


def _string(s: str) -> bytes:
    raw = s.encode("utf-8")
    return _U32.pack(len(raw)) + raw


def _map(pairs: dict[str, str]) -> bytes:
    body = b"".join(_string(k) + _string(v) for k, v in pairs.items())
    return _U32.pack(len(body)) + body


def _record(opcode: int, body: bytes) -> bytes:
    return bytes([opcode]) + _U64.pack(len(body)) + body


class McapWriter:
    """Writes one MCAP file as a sequence of byte strings.

    Call :meth:`schema` and :meth:`channel` before a channel's first
    :meth:`message`; take the bytes written so far with :meth:`take` (or let
    :meth:`finish` return the rest). Message times are nanoseconds.

    Args:
        profile: the Header's profile ("" for none).
        library: the Header's library string.
        chunk_bytes: close a chunk once its records exceed this size.
    """

    def __init__(self, profile: str = "", library: str = "rtm", chunk_bytes: int = 1 << 20) -> None:
        self._out: list[bytes] = [MAGIC, _record(OP_HEADER, _string(profile) + _string(library))]
        self._offset = sum(len(b) for b in self._out)
        self._chunk_bytes = chunk_bytes
        self._schemas: list[bytes] = []
        self._channels: list[bytes] = []
        self._chunk_indexes: list[bytes] = []
        self._chunk: list[bytes] = []
        self._chunk_size = 0
        self._chunk_start = self._chunk_end = 0
        self._index: dict[int, list[tuple[int, int]]] = {}
        self._counts: dict[int, int] = {}
        self._sequence: dict[int, int] = {}
        self._n_channels = 0
        self._first: int | None = None
        self._last: int | None = None
        self._finished = False

    def schema(self, name: str, encoding: str, data: bytes) -> int:
        """Register a schema (e.g. ``jsonschema``); returns its id (1, 2, ...)."""
        sid = len(self._schemas) + 1
        body = _U16.pack(sid) + _string(name) + _string(encoding) + _U32.pack(len(data)) + data
        self._schemas.append(_record(OP_SCHEMA, body))
        self._in_chunk(self._schemas[-1])
        return sid

    def channel(
        self,
        topic: str,
        schema_id: int,
        encoding: str = "json",
        metadata: dict[str, str] | None = None,
    ) -> int:
        """Register a channel; returns its id (0, 1, ...)."""
        cid = self._n_channels
        self._n_channels += 1
        body = (
            _U16.pack(cid)
            + _U16.pack(schema_id)
            + _string(topic)
            + _string(encoding)
            + _map(metadata or {})
        )
        self._channels.append(_record(OP_CHANNEL, body))
        self._counts[cid] = 0
        self._sequence[cid] = 0
        self._in_chunk(self._channels[-1])
        return cid

    def message(self, channel_id: int, log_time_ns: int, data: bytes) -> None:
        """One message on a registered channel (publish time = log time)."""
        seq = self._sequence[channel_id]
        self._sequence[channel_id] = seq + 1
        head = _MESSAGE_HEAD.pack(
            OP_MESSAGE, 22 + len(data), channel_id, seq & 0xFFFFFFFF, log_time_ns, log_time_ns
        )
        if not self._index:  # the chunk's first message
            self._chunk_start = self._chunk_end = log_time_ns
        else:
            self._chunk_start = min(self._chunk_start, log_time_ns)
            self._chunk_end = max(self._chunk_end, log_time_ns)
        self._index.setdefault(channel_id, []).append((log_time_ns, self._chunk_size))
        self._in_chunk(head + data)
        self._counts[channel_id] += 1
        self._first = log_time_ns if self._first is None else min(self._first, log_time_ns)
        self._last = log_time_ns if self._last is None else max(self._last, log_time_ns)
        if self._chunk_size >= self._chunk_bytes:
            self._close_chunk()

    def _in_chunk(self, data: bytes) -> None:
        self._chunk.append(data)
        self._chunk_size += len(data)

    def _emit(self, data: bytes) -> None:
        self._out.append(data)
        self._offset += len(data)

    def _close_chunk(self) -> None:
        if not self._chunk:
            return
        records = b"".join(self._chunk)
        body = (
            _U64.pack(self._chunk_start)
            + _U64.pack(self._chunk_end)
            + _U64.pack(len(records))
            + _U32.pack(zlib.crc32(records))
            + _string("")
            + _U64.pack(len(records))
            + records
        )
        chunk = _record(OP_CHUNK, body)
        chunk_start = self._offset
        self._emit(chunk)
        index_start = self._offset
        offsets: list[bytes] = []
        for cid in sorted(self._index):
            entries = self._index[cid]
            payload = b"".join(_U64.pack(t) + _U64.pack(o) for t, o in entries)
            offsets.append(_U16.pack(cid) + _U64.pack(self._offset))
            self._emit(
                _record(OP_MESSAGE_INDEX, _U16.pack(cid) + _U32.pack(len(payload)) + payload)
            )
        offset_map = b"".join(offsets)
        self._chunk_indexes.append(
            _record(
                OP_CHUNK_INDEX,
                _U64.pack(self._chunk_start)
                + _U64.pack(self._chunk_end)
                + _U64.pack(chunk_start)
                + _U64.pack(len(chunk))
                + _U32.pack(len(offset_map))
                + offset_map
                + _U64.pack(self._offset - index_start)
                + _string("")
                + _U64.pack(len(records))
                + _U64.pack(len(records)),
            )
        )
        self._chunk = []
        self._chunk_size = 0
        self._index = {}
        self._chunk_start = self._chunk_end = 0

    def take(self) -> bytes:
        """The bytes written since the last call."""
        out = b"".join(self._out)
        self._out = []
        return out

    def finish(self) -> bytes:
        """Close the last chunk, write the summary and footer; the remaining bytes."""
        if self._finished:
            return b""
        self._finished = True
        self._close_chunk()
        self._emit(_record(OP_DATA_END, _U32.pack(0)))  # 0: data-section CRC not computed
        summary_start = self._offset
        groups: list[tuple[int, int, int]] = []

        def group(opcode: int, records: list[bytes]) -> None:
            if records:
                start = self._offset
                for r in records:
                    self._emit(r)
                groups.append((opcode, start, self._offset - start))

        group(OP_SCHEMA, self._schemas)
        group(OP_CHANNEL, self._channels)
        counts = b"".join(_U16.pack(c) + _U64.pack(n) for c, n in sorted(self._counts.items()))
        stats = (
            _U64.pack(sum(self._counts.values()))
            + _U16.pack(len(self._schemas))
            + _U32.pack(len(self._channels))
            + _U32.pack(0)  # attachments
            + _U32.pack(0)  # metadata
            + _U32.pack(len(self._chunk_indexes))
            + _U64.pack(self._first or 0)
            + _U64.pack(self._last or 0)
            + _U32.pack(len(counts))
            + counts
        )
        group(OP_STATISTICS, [_record(OP_STATISTICS, stats)])
        group(OP_CHUNK_INDEX, self._chunk_indexes)
        summary_offset_start = self._offset
        for opcode, start, length in groups:
            self._emit(
                _record(OP_SUMMARY_OFFSET, bytes([opcode]) + _U64.pack(start) + _U64.pack(length))
            )
        tail = b"".join(self._out)
        # The summary CRC covers the summary (and offsets) up to the footer's summary_crc.
        summary_bytes = tail[len(tail) - (self._offset - summary_start) :]
        footer_head = bytes([OP_FOOTER]) + _U64.pack(20) + _U64.pack(summary_start)
        footer_head += _U64.pack(summary_offset_start)
        crc = zlib.crc32(summary_bytes + footer_head)
        self._emit(footer_head + _U32.pack(crc))
        self._emit(MAGIC)
        return self.take()

    def stream(self) -> Iterator[bytes]:
        """Yield what is written so far (for generators that interleave)."""
        data = self.take()
        if data:
            yield data

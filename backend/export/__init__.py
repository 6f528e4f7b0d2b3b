"""Runs leave rtm: event logs (XES, CSV) and recordings (MCAP) of run records,
written by streaming code of our own; XES logs read back for conformance.
Formats and mappings: docs/execution.md."""

from backend.export.csv_log import CSV_COLUMNS, csv_stream
from backend.export.events import LogEvent, TraceInfo, iso_timestamp, log_events
from backend.export.mcap_writer import McapWriter
from backend.export.recording import mcap_stream
from backend.export.robot_trace import TraceSample, read_trace
from backend.export.xes import xes_stream
from backend.export.xes_read import XesEvent, XesTrace, read_xes

__all__ = [
    "CSV_COLUMNS",
    "LogEvent",
    "McapWriter",
    "TraceInfo",
    "TraceSample",
    "XesEvent",
    "XesTrace",
    "csv_stream",
    "iso_timestamp",
    "log_events",
    "mcap_stream",
    "read_trace",
    "read_xes",
    "xes_stream",
]

"""Reading XES event logs (IEEE 1849-2016) one trace at a time.

The reader streams the file with ``xml.etree.ElementTree.iterparse`` and
clears each trace once it is handed out, so a large log costs the memory of
its largest trace. Attribute values are typed by their element (string,
int, float, boolean, date as its text, id); nested attributes and
lists are skipped. Logs of other tools (pm4py, ProM, Disco) read the same
way as rtm's own.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO
from xml.etree.ElementTree import Element, ParseError, iterparse

from pydantic import BaseModel, ConfigDict, Field

from backend.petri.errors import NetError

AttributeValue = str | int | float | bool

MAX_TRACES = 1_000_000


class XesEvent(BaseModel):
    """One event: its activity (concept:name), lifecycle and attributes."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str
    lifecycle: str | None = None
    attributes: dict[str, AttributeValue] = Field(default_factory=dict)


class XesTrace(BaseModel):
    """One trace: its name (concept:name), attributes and events in order."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str
    attributes: dict[str, AttributeValue] = Field(default_factory=dict)
    events: list[XesEvent] = Field(default_factory=list)


def _local(tag: str) -> str:
    return tag.rpartition("}")[2]


def _value(el: Element) -> AttributeValue | None:
    kind, raw = _local(el.tag), el.get("value")
    if raw is None:
        return None
    try:
        if kind == "int":
            return int(raw)
        if kind == "float":
            return float(raw)
    except ValueError:
        return raw
    if kind == "boolean":
        return raw.strip().lower() == "true"
    return raw


def _attributes(el: Element) -> dict[str, AttributeValue]:
    out: dict[str, AttributeValue] = {}
    for child in el:
        if _local(child.tag) in ("event", "trace"):
            continue
        key, value = child.get("key"), _value(child)
        if key is not None and value is not None:
            out[key] = value
    return out


def read_xes(source: str | Path | BinaryIO) -> Iterator[XesTrace]:
    """The traces of an XES log, in order.

    Raises:
        NetError: not XML, or no ``<log>`` root (names the line and column).
    """
    depth = 0
    seen_log = False
    n = 0
    try:
        for kind, el in iterparse(source, events=("start", "end")):
            tag = _local(el.tag)
            if kind == "start":
                depth += 1
                if depth == 1:
                    if tag != "log":
                        raise NetError("XES log", f"the root element is <{tag}>, not <log>")
                    seen_log = True
                continue
            depth -= 1
            if tag == "trace" and depth == 1:
                attrs = _attributes(el)
                events = []
                for ev in el:
                    if _local(ev.tag) != "event":
                        continue
                    a = _attributes(ev)
                    name = a.get("concept:name")
                    lifecycle = a.get("lifecycle:transition")
                    events.append(
                        XesEvent(
                            name="" if name is None else str(name),
                            lifecycle=None if lifecycle is None else str(lifecycle),
                            attributes=a,
                        )
                    )
                n += 1
                if n > MAX_TRACES:
                    raise NetError("XES log", f"more than {MAX_TRACES} traces")
                yield XesTrace(
                    name=str(attrs.get("concept:name", f"trace {n}")),
                    attributes=attrs,
                    events=events,
                )
                el.clear()
    except ParseError as err:
        line, col = err.position
        raise NetError("XES log", f"not well-formed XML at line {line}, column {col}") from None
    if not seen_log:
        raise NetError("XES log", "empty document: no <log> element")

"""XES event logs (IEEE 1849-2016), written as a stream.

One ``<log>`` with the standard extensions (Concept, Time, Lifecycle,
Organizational, Cost), one ``<trace>`` per run and one ``<event>`` per
:class:`~backend.export.events.LogEvent`. Attributes outside the standard
extensions carry the ``rtm:`` prefix (the standard allows undeclared keys).
The writer yields text chunks and keeps nothing but the current event, so a
log of any size is written in constant memory; pm4py's ``read_xes``, ProM
and Disco read it.

The mapping (docs/execution.md has the table): concept:name = activity
(action, transition, ``operator:<record>``), lifecycle:transition = start,
complete or ate_abort, time:timestamp = the run's origin + the record's t,
org:resource = the action's task server or the operator, cost:total = the
action's reported cost, rtm:outcome = its status; trace concept:name = the
run id, rtm:seed and rtm:policy = how the run chose its actions.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from xml.sax.saxutils import quoteattr

from backend.export.events import LogEvent, TraceInfo, iso_timestamp

XES_HEADER = """<?xml version="1.0" encoding="UTF-8"?>
<log xes.version="1849-2016" xes.features="" xmlns="http://www.xes-standard.org/">
  <extension name="Concept" prefix="concept" uri="http://www.xes-standard.org/concept.xesext"/>
  <extension name="Time" prefix="time" uri="http://www.xes-standard.org/time.xesext"/>
  <extension name="Lifecycle" prefix="lifecycle" uri="http://www.xes-standard.org/lifecycle.xesext"/>
  <extension name="Organizational" prefix="org" uri="http://www.xes-standard.org/org.xesext"/>
  <extension name="Cost" prefix="cost" uri="http://www.xes-standard.org/cost.xesext"/>
  <global scope="trace">
    <string key="concept:name" value="__INVALID__"/>
  </global>
  <global scope="event">
    <string key="concept:name" value="__INVALID__"/>
    <string key="lifecycle:transition" value="complete"/>
    <date key="time:timestamp" value="1970-01-01T00:00:00.000000+00:00"/>
  </global>
  <classifier name="Activity" keys="concept:name"/>
  <classifier name="Activity and lifecycle" keys="concept:name lifecycle:transition"/>
  <string key="concept:name" value="rtm runs"/>
"""
XES_FOOTER = "</log>\n"


_PLAIN = frozenset("&<>\"'\n\r\t")


def _string(key: str, value: str) -> str:
    # Most values are identifiers: escape only when a character needs it.
    if _PLAIN.isdisjoint(value):
        return f'<string key="{key}" value="{value}"/>'
    return f'<string key="{key}" value={quoteattr(value)}/>'


def event_xml(e: LogEvent) -> str:
    """One ``<event>`` element (a line of the log)."""
    parts = [
        _string("concept:name", e.name),
        _string("lifecycle:transition", e.lifecycle),
        f'<date key="time:timestamp" value="{iso_timestamp(e.unix_s)}"/>',
        _string("rtm:kind", e.kind),
        f'<int key="rtm:seq" value="{e.seq}"/>',
    ]
    if e.resource is not None:
        parts.append(_string("org:resource", e.resource))
    if e.place is not None:
        parts.append(_string("rtm:place", e.place))
    if e.request_id is not None:
        parts.append(_string("rtm:request_id", e.request_id))
    if e.outcome is not None:
        parts.append(_string("rtm:outcome", e.outcome))
    if e.cost is not None:
        parts.append(f'<float key="cost:total" value="{e.cost!r}"/>')
    if e.delta is not None:
        parts.append(f'<int key="rtm:delta" value="{e.delta}"/>')
    if e.selection is not None:
        parts.append(_string("rtm:selection", e.selection))
    if e.why is not None:
        parts.append(_string("rtm:why", e.why))
    return "    <event>" + "".join(parts) + "</event>\n"


def trace_open(info: TraceInfo) -> str:
    """``<trace>`` with the run's attributes."""
    parts = [_string("concept:name", info.run_id)]
    if info.net is not None:
        parts.append(_string("rtm:net", info.net))
    if info.seed is not None:
        parts.append(f'<int key="rtm:seed" value="{info.seed}"/>')
    if info.policy is not None:
        parts.append(_string("rtm:policy", info.policy))
    return "  <trace>" + "".join(parts) + "\n"


def xes_stream(
    traces: Iterable[tuple[TraceInfo, Iterable[LogEvent]]], batch: int = 512
) -> Iterator[str]:
    """The XES document of ``traces`` as text chunks (about ``batch`` events each).

    Args:
        traces: (trace attributes, its events) per run; both may be lazy.
        batch: events joined into one chunk (fewer, larger writes).
    """
    yield XES_HEADER
    for info, events in traces:
        chunk = [trace_open(info)]
        for e in events:
            chunk.append(event_xml(e))
            if len(chunk) >= batch:
                yield "".join(chunk)
                chunk = []
        chunk.append("  </trace>\n")
        yield "".join(chunk)
    yield XES_FOOTER

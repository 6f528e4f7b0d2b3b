"""Conformance of event logs against a net (token-based replay of
:mod:`backend.analysis.conformance`), for the API and ``rtm conformance``.

A log's traces become firing sequences as follows. In a log written by rtm
(its events carry ``rtm:kind``) the ``firing`` events are the transitions
and the operator's ``token_changed`` events are token changes; actions and
other operator actions do not move tokens. In a log of another tool (pm4py,
ProM, Disco) every event whose lifecycle is ``complete`` (or absent) is a
firing of the transition whose id, else whose label, is its concept:name.
"""

from __future__ import annotations

import asyncio
import io
from collections.abc import Iterable, Iterator

from pydantic import BaseModel, ConfigDict, Field, JsonValue

from backend.analysis.conformance import Step, TraceFitness, final_marking_of, token_replay
from backend.export import XesTrace, log_events, read_xes
from backend.petri.compiled import CompiledNet
from backend.petri.document import NetDocument
from backend.petri.errors import NetError
from backend.services.nets import NetService
from backend.services.runs import RunManager


class ConformancePublic(BaseModel):
    """Replay of a log: fitness per trace and overall, where it failed."""

    model_config = ConfigDict(extra="forbid")

    net: str
    fitness: float = Field(description="1/2(1 - m/c) + 1/2(1 - r/p), counters summed over traces")
    traces: int
    fitting_traces: int = Field(description="traces with fitness 1")
    produced: int
    consumed: int
    missing: int
    remaining: int
    final_marking: dict[str, int]
    failing_transitions: dict[str, int] = Field(
        description="transition -> firings logged while it was not enabled"
    )
    failing_places: list[str] = Field(
        description="places with missing or remaining tokens, worst first"
    )
    missing_by_place: dict[str, int]
    remaining_by_place: dict[str, int]
    per_trace: list[TraceFitness]


def _labels(doc: NetDocument) -> dict[str, str]:
    """Activity name -> transition id: ids first, then unique labels."""
    out: dict[str, str] = {}
    seen: dict[str, int] = {}
    for t in doc.net.transitions:
        if t.name:
            seen[t.name] = seen.get(t.name, 0) + 1
    for t in doc.net.transitions:
        if t.name and seen[t.name] == 1:
            out[t.name] = t.id
    for t in doc.net.transitions:
        out[t.id] = t.id
    return out


def steps_of(trace: XesTrace, labels: dict[str, str]) -> list[Step]:
    """The replay steps of one XES trace (see the module docstring)."""
    ours = any("rtm:kind" in e.attributes for e in trace.events)
    steps: list[Step] = []
    for e in trace.events:
        if ours:
            kind = e.attributes.get("rtm:kind")
            if kind == "firing":
                steps.append(Step(labels.get(e.name, e.name)))
            elif kind == "operator" and e.name == "operator:token_changed":
                place = e.attributes.get("rtm:place")
                delta = e.attributes.get("rtm:delta")
                if isinstance(place, str) and isinstance(delta, int):
                    steps.append(Step(None, place, delta))
            continue
        if e.lifecycle in (None, "complete"):
            steps.append(Step(labels.get(e.name, e.name)))
    return steps


def steps_of_records(records: Iterable[dict[str, JsonValue]]) -> Iterator[Step]:
    """The replay steps of one stored run, straight from its records."""
    for e in log_events(records):
        if e.kind == "firing":
            yield Step(e.name)
        elif e.name == "operator:token_changed" and e.place is not None and e.delta is not None:
            yield Step(None, e.place, e.delta)


def check(
    doc: NetDocument,
    traces: Iterable[tuple[str, Iterable[Step]]],
    final_marking: dict[str, int] | None = None,
    name: str | None = None,
) -> ConformancePublic:
    """Replay ``traces`` on ``doc``; the final marking is found from the net
    when not given (:func:`backend.analysis.conformance.final_marking_of`).

    Raises:
        NetError: no unique final marking, or one naming an unknown place.
    """
    final = final_marking if final_marking is not None else final_marking_of(doc)
    result = token_replay(CompiledNet.from_net(doc.net), traces, final)
    per_trace = result.traces
    return ConformancePublic(
        net=name or doc.name,
        fitness=result.fitness,
        traces=len(per_trace),
        fitting_traces=sum(t.fitness == 1.0 for t in per_trace),
        produced=result.produced,
        consumed=result.consumed,
        missing=result.missing,
        remaining=result.remaining,
        final_marking=result.final_marking,
        failing_transitions=result.failing_transitions,
        failing_places=result.failing_places,
        missing_by_place=result.missing_by_place,
        remaining_by_place=result.remaining_by_place,
        per_trace=per_trace,
    )


def check_xes(
    doc: NetDocument,
    traces: Iterable[XesTrace],
    final_marking: dict[str, int] | None = None,
    name: str | None = None,
) -> ConformancePublic:
    """Replay the traces of an XES log (:func:`backend.export.read_xes`)."""
    labels = _labels(doc)
    return check(doc, ((t.name, steps_of(t, labels)) for t in traces), final_marking, name)


def check_xes_text(
    doc: NetDocument, xes: str, final_marking: dict[str, int] | None = None
) -> ConformancePublic:
    """Replay an XES log given as text (an API body)."""
    traces = read_xes(io.BytesIO(xes.encode("utf-8")))
    return require_traces(check_xes(doc, traces, final_marking))


def require_traces(result: ConformancePublic) -> ConformancePublic:
    if result.traces == 0:
        raise NetError("log", "has no traces to replay")
    return result


def _stored_records(
    runs: RunManager, run_id: str, page: int = 5_000
) -> Iterator[dict[str, JsonValue]]:
    after = 0
    while True:
        chunk = runs.stored_records(run_id, after=after, limit=page)
        if not chunk:
            return
        yield from chunk
        after = chunk[-1]["seq"]


def check_runs(
    runs: RunManager,
    doc: NetDocument,
    run_ids: list[str],
    final_marking: dict[str, int] | None = None,
) -> ConformancePublic:
    """Replay the stored runs ``run_ids`` on ``doc``, one run's records at a
    time whatever the length of the history."""
    traces = ((rid, steps_of_records(_stored_records(runs, rid))) for rid in run_ids)
    return require_traces(check(doc, traces, final_marking))


class ConformanceService:
    """``POST /api/nets/{id}/analysis/conformance``: an XES log, or stored
    runs of the net, replayed on its newest revision."""

    def __init__(self, nets: NetService, runs: RunManager) -> None:
        self.nets = nets
        self.runs = runs

    async def check(
        self,
        net_id: str,
        xes: str | None = None,
        run_ids: list[str] | None = None,
        final_marking: dict[str, int] | None = None,
    ) -> ConformancePublic:
        """Replay ``xes`` when given, else the runs ``run_ids`` (default: all
        of the net's); call it on the event loop, which flushes the live runs
        before the replay reads their records in a worker thread.

        Raises:
            NotFound: no net ``net_id``, or a run that does not exist.
            NetError: a run of another net, a log without traces, a final
                marking that names an unknown place or cannot be found.
        """
        doc = self.nets.document(net_id)
        if xes is not None:
            return await asyncio.to_thread(check_xes_text, doc, xes, final_marking)
        ids = self.runs_to_check(net_id, run_ids)
        return await asyncio.to_thread(check_runs, self.runs, doc, ids, final_marking)

    def runs_to_check(self, net_id: str, run_ids: list[str] | None = None) -> list[str]:
        """The stored runs to replay (all of the net's when ``run_ids`` is
        None), live ones flushed first.

        Raises:
            NetError: a run of another net. NotFound: a run that does not exist.
        """
        if run_ids is None:
            rows = self.runs.list(net_id)
        else:
            rows = []
            for rid in run_ids:
                row = self.runs.summary(rid)
                if row.net_id != net_id:
                    raise NetError(
                        f"run_ids: run {rid}", f"is a run of net {row.net_id!r}, not {net_id!r}"
                    )
                rows.append(row)
        for row in rows:
            self.runs.flush(row.id)
        return [row.id for row in rows]

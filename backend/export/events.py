"""Run records as an event log: what one record becomes in XES, CSV and MCAP.

A run's records (:mod:`backend.executor.records`, the stored JSON form) are
mapped to *log events*, the rows every export format shares:

* ``action_started`` -> the primitive action, lifecycle ``start``;
* ``action_finished`` (not ignored) -> the action, lifecycle ``complete``,
  with its outcome (status) and cost;
* ``action_cancelled`` -> the action, lifecycle ``ate_abort`` (XES standard
  lifecycle model: an activity instance aborted after it started);
* ``fired`` -> the transition, lifecycle ``complete`` (a firing is atomic);
* ``token_changed``, ``paused``, ``resumed``, ``step_granted``, ``stopped``
  -> an operator action ``operator:<type>``, lifecycle ``complete``, whose
  resource is the operator (``who``).

Every other record (dispatches, events reported by actions, breakpoints,
the run's start and end) is context: it adds attributes (the task server,
the run's seed) but no event. The mapping is one pass with memory bounded
by the actions running at once, so a log of any length streams.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict, JsonValue

EventKind = Literal["action", "firing", "operator"]
Lifecycle = Literal["start", "complete", "ate_abort"]

_LIFECYCLE: dict[str, Lifecycle] = {
    "action_started": "start",
    "action_finished": "complete",
    "action_cancelled": "ate_abort",
}
"""Action records and the XES lifecycle transition of their event."""

OPERATOR_RECORDS = ("token_changed", "paused", "resumed", "step_granted", "stopped")
"""Record types that are an operator's action."""


@dataclass(frozen=True, slots=True)
class LogEvent:
    """One event of a run's log: a row of the CSV, an ``<event>`` of XES.

    A slotted dataclass, not a pydantic model: it is built by this module
    only, never parsed, and exports make one per record (validation cost 40 %
    of an export's time).

    Attributes:
        seq: the record's sequence number (1-based in the service's store).
        kind: action, firing or operator.
        name: the activity (XES concept:name): action, transition, or
            ``operator:<record type>``.
        lifecycle: XES lifecycle:transition.
        t_s: seconds since the run's time origin (the record's ``t``).
        unix_s: absolute time (XES time:timestamp), the origin's Unix time
            plus ``t_s``.
        resource: XES org:resource: the task server of an action, the
            operator of an operator action.
        place: the primitive-task place of an action, the place of a token change.
        transition: the transition of a firing.
        request_id: the action instance.
        outcome: success, failure or error (completed actions).
        cost: the cost the action reported.
        delta: the token change of an operator insertion (> 0) or removal.
        selection: how the action was chosen, the dispatch record's
            ``selection.draw``: fixed (a policy that does not draw),
            exploration or probability (the learning automaton).
        why: the operator's reason, or why an action was cancelled.
    """

    seq: int
    kind: EventKind
    name: str
    lifecycle: Lifecycle
    t_s: float
    unix_s: float
    resource: str | None = None
    place: str | None = None
    transition: str | None = None
    request_id: str | None = None
    outcome: str | None = None
    cost: float | None = None
    delta: int | None = None
    selection: str | None = None
    why: str | None = None


class TraceInfo(BaseModel):
    """What a trace (one run) says about itself (XES trace attributes).

    Attributes:
        run_id: the run (XES concept:name of the trace).
        net: the net's name.
        seed: the seed of the run's random choices.
        policy: the action-selection policy (learned, highest_reliability, first).
        origin_unix_s: Unix time of the run's t = 0, used when the records
            carry none (runs recorded before ``run_started`` had it).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    run_id: str
    net: str | None = None
    seed: int | None = None
    policy: str | None = None
    origin_unix_s: float = 0.0


_SECONDS: dict[int, str] = {}


def iso_timestamp(unix_s: float) -> str:
    """xs:dateTime in UTC with microseconds, as XES time:timestamp wants it.

    >>> iso_timestamp(0.25)
    '1970-01-01T00:00:00.250000+00:00'
    >>> iso_timestamp(1.9999999)
    '1970-01-01T00:00:02.000000+00:00'
    """
    us = round(unix_s * 1_000_000)
    whole, frac = divmod(us, 1_000_000)
    prefix = _SECONDS.get(whole)
    if prefix is None:  # one datetime per second of the log, not per event
        if len(_SECONDS) > 4096:
            _SECONDS.clear()
        prefix = _SECONDS[whole] = datetime.fromtimestamp(whole, UTC).strftime("%Y-%m-%dT%H:%M:%S")
    return f"{prefix}.{frac:06d}+00:00"


def _selection(record: dict[str, JsonValue]) -> str | None:
    """The dispatch's ``selection.draw``: fixed, exploration or probability."""
    sel = record.get("selection")
    return sel.get("draw") if isinstance(sel, dict) else None


def log_events(
    records: Iterable[dict[str, JsonValue]], origin_unix_s: float = 0.0
) -> Iterator[LogEvent]:
    """The log events of one run's records, in record order.

    Args:
        records: the run's records in ``seq`` order (JSON form, as stored
            or as ``rtm run --json`` prints them).
        origin_unix_s: Unix time of t = 0 when a ``run_started`` record
            carries no ``t_unix_origin`` of its own.
    """
    origin = origin_unix_s
    running: dict[str, tuple[str, str | None, str | None, str | None]] = {}
    build = LogEvent
    for r in records:
        kind = r.get("type")
        seq, t = r["seq"], r["t"]
        if kind == "run_started":
            if r.get("t_unix_origin") is not None:
                origin = r["t_unix_origin"]
        elif kind == "dispatched":
            running[r["request_id"]] = (r["action"], r.get("server"), r["place"], _selection(r))
        elif kind in _LIFECYCLE:
            if r.get("ignored"):
                continue  # a report for a request no longer live: no event
            rid = r["request_id"]
            known = running.get(rid) if kind == "action_started" else running.pop(rid, None)
            action, server, place, sel = known or (
                r.get("action") or "?",
                None,
                r.get("place"),
                None,
            )
            finished = kind == "action_finished"
            yield build(
                seq=seq,
                kind="action",
                name=action,
                lifecycle=_LIFECYCLE[kind],
                t_s=t,
                unix_s=origin + t,
                resource=server,
                place=place,
                request_id=rid,
                outcome=r["status"] if finished else None,
                cost=r.get("cost") if finished else None,
                why=r.get("reason") if kind == "action_cancelled" else None,
                selection=sel,
            )
        elif kind == "fired":
            yield build(
                seq=seq,
                kind="firing",
                name=r["transition"],
                lifecycle="complete",
                t_s=t,
                unix_s=origin + t,
                transition=r["transition"],
            )
        elif kind in OPERATOR_RECORDS:
            yield build(
                seq=seq,
                kind="operator",
                name=f"operator:{kind}",
                lifecycle="complete",
                t_s=t,
                unix_s=origin + t,
                resource=r.get("who"),
                place=r.get("place"),
                delta=r.get("delta"),
                why=r.get("why"),
            )

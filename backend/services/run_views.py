"""What the service says about a run: the REST views and the websocket's
status messages, one pydantic model each.

:class:`RunStatus` holds the fields the run websocket's ``snapshot`` and
``state`` messages share (``backend/api/messages.py`` adds the other
messages); :class:`RunView` is ``GET /api/runs/{id}`` and the answer of every
operator command; :class:`RunSummary` a row of ``GET /api/runs``.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, JsonValue


class _View(BaseModel):
    model_config = ConfigDict(extra="forbid")


class RunningAction(_View):
    place: str
    action: str
    server: str | None = None
    request_id: str
    started_at: float | None = Field(
        default=None, description="wall-clock seconds when its task server reported it started"
    )


class RunStatus(_View):
    """A run's state, marking, enabled transitions and running actions."""

    type: str
    run_id: str
    state: str
    marking: dict[str, int]
    enabled: list[str]
    running: list[RunningAction]
    last_seq: int = Field(ge=0)
    stepping: bool = Field(
        default=False, description="held in step mode (a net without a step place)"
    )
    step_pending: int = Field(default=0, ge=0, description="step grants not spent yet")


class Snapshot(RunStatus):
    """First message of the run websocket, once: the status at connect time."""

    type: Literal["snapshot"] = "snapshot"


class StateMsg(RunStatus):
    """The run's status after some records; coalescable (the newest wins)."""

    type: Literal["state"] = "state"


class Breakpoints(_View):
    transitions: list[str] = Field(default_factory=list)
    places: list[str] = Field(default_factory=list)


class RunSummary(_View):
    """One run of ``GET /api/runs``."""

    id: str
    net_id: str
    net_revision: int
    state: str
    last_seq: int
    created_at: float
    updated_at: float


class RunView(RunSummary):
    """The public view of a run: its summary, marking, enabled transitions,
    running actions, step mode, options and breakpoints."""

    marking: dict[str, int]
    enabled: list[str]
    running: list[RunningAction]
    paused: bool
    stepping: bool
    step_pending: int
    options: dict[str, JsonValue] = Field(description="how the run executes (RunOptions)")
    breakpoints: Breakpoints
    t_origin_monotonic: float | None = Field(
        description="CLOCK_MONOTONIC instant a live run's record times count from"
    )


class MarkingAt(_View):
    """``GET /api/runs/{id}/marking?seq=``: the marking right after a record."""

    run_id: str
    seq: int
    marking: dict[str, int]

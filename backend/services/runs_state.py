"""The lifecycle of a run, as an enum with guarded moves."""

from __future__ import annotations

from enum import StrEnum


class RunState(StrEnum):
    CREATED = "created"
    RUNNING = "running"
    PAUSED = "paused"
    FINISHED = "finished"
    STOPPED = "stopped"
    INTERRUPTED = "interrupted"
    FAILED = "failed"


LIVE = (RunState.RUNNING, RunState.PAUSED)
"""States with an executor in memory (the ones a dead server interrupts)."""

STARTABLE = (RunState.CREATED, RunState.INTERRUPTED)
"""States from which ``start`` (or ``resume``) builds an executor."""

FINAL = (RunState.FINISHED, RunState.STOPPED, RunState.FAILED)

"""The lifecycle of a run: its states and the one table of allowed moves.

::

    created ──start──> running <──resume/pause──> paused
       │                  │ │                       │
       │ stop             │ └─ finish, stop, fail ──┤── finished | stopped | failed
       v                  v                         │
    stopped          interrupted <── server down ───┘
                          │ start (continue from the stored marking)
                          └──────> running

Every write of a run's state goes through :func:`move` (or carries
:func:`sources` into the store's record transaction), and the store applies
it as a conditional update (``... WHERE state IN sources``), so a move not
in :data:`MOVES` is refused even when two writers race. The live run's state
follows its typed records (:func:`state_after`), never strings.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Protocol

from backend.executor.records import Paused, Resumed, RunFinished
from backend.services.errors import StateConflict


class RunState(StrEnum):
    CREATED = "created"
    RUNNING = "running"
    PAUSED = "paused"
    FINISHED = "finished"
    STOPPED = "stopped"
    INTERRUPTED = "interrupted"
    FAILED = "failed"


MOVES: dict[RunState, frozenset[RunState]] = {
    RunState.CREATED: frozenset({RunState.RUNNING, RunState.STOPPED}),
    RunState.RUNNING: frozenset(
        {
            RunState.PAUSED,
            RunState.FINISHED,
            RunState.STOPPED,
            RunState.INTERRUPTED,
            RunState.FAILED,
        }
    ),
    RunState.PAUSED: frozenset(
        {
            RunState.RUNNING,
            RunState.FINISHED,
            RunState.STOPPED,
            RunState.INTERRUPTED,
            RunState.FAILED,
        }
    ),
    RunState.INTERRUPTED: frozenset({RunState.RUNNING, RunState.STOPPED}),
    RunState.FINISHED: frozenset(),
    RunState.STOPPED: frozenset(),
    RunState.FAILED: frozenset(),
}
"""state -> the states it may move to; the final states move nowhere."""

LIVE = (RunState.RUNNING, RunState.PAUSED)
"""States with an executor in memory (the ones a dead server interrupts)."""

STARTABLE = (RunState.CREATED, RunState.INTERRUPTED)
"""States from which ``start`` (or ``resume``) builds an executor."""

FINAL = tuple(s for s, moves in MOVES.items() if not moves)
"""States a run never leaves: finished, stopped, failed."""


class IllegalMove(StateConflict):
    """A move the lifecycle table does not allow."""

    def __init__(self, run_id: str, found: str, to: RunState) -> None:
        super().__init__(
            f"run {run_id!r} is {found}; it cannot become {to.value}",
            element=f"run {run_id}",
            problem=f"{found} -> {to.value} is not a move of the run lifecycle",
        )
        self.found = found
        self.to = to


def sources(to: RunState) -> tuple[str, ...]:
    """The states from which a run may move to ``to`` (and ``to`` itself:
    writing the state a run already has is no move)."""
    return tuple(s.value for s, moves in MOVES.items() if to in moves or s is to)


def allowed(found: str, to: RunState) -> bool:
    return found in sources(to)


class _StateStore(Protocol):
    def move_run_state(self, run_id: str, state: str, allowed_from: tuple[str, ...]) -> str: ...


def move(store: _StateStore, run_id: str, to: RunState) -> None:
    """Write ``to`` as the run's state if the table allows the move from the
    stored state (checked in the same conditional update that writes it).

    Raises:
        IllegalMove: the stored state may not move to ``to``.
        NotFound: no such run.
    """
    found = store.move_run_state(run_id, to.value, sources(to))
    if not allowed(found, to):
        raise IllegalMove(run_id, found, to)


def state_after(record: object, current: RunState) -> RunState:
    """The live run's state once ``record`` is written: pause and resume
    records move it, the run_finished record ends it (stopped by an
    operator, finished otherwise)."""
    if isinstance(record, Paused):
        return RunState.PAUSED
    if isinstance(record, Resumed):
        return RunState.RUNNING
    if isinstance(record, RunFinished):
        return RunState.STOPPED if record.reason == "stopped" else RunState.FINISHED
    return current

"""Series of runs in the service: N runs of a net one after another, so the
learning scheme (paper III.C, eqs. 8-10) trains across them without a
browser or a script holding the loop.

A series is a row of the store (:mod:`backend.store.series`); its driver is
one asyncio task that creates run k, starts it, waits for its end and goes
on. Its lifecycle (:class:`SeriesState`):

``running -> finished`` (every run finished), ``-> stopped`` (stop, or an
operator stopped one of its runs) or ``-> failed`` (a run failed or could
not start; the message says which and why). A service shutdown leaves a
running series ``running`` with its current run ``interrupted``; at the next
start :meth:`SeriesManager.recover` resumes that run (its tokens and
actions as the run manager restores them) and the series goes on.

Seeds: with ``options.seed`` = s, run k (from 0) has seed s + k, the
convention of ``examples/puma_learning.py --first-seed``; without one every
run gets a fresh seed from the run manager.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from enum import StrEnum

from pydantic import BaseModel, ConfigDict, Field

from backend.services.errors import ServiceError, StateConflict, Unavailable
from backend.services.runs import RunManager, RunOptions
from backend.services.runs_state import FINAL, STARTABLE, RunState
from backend.store import SeriesRow, SeriesTable, Store

log = logging.getLogger("rtm.series")

MAX_RUNS = 100_000
START_RETRIES = 20  # a run that cannot start yet (task servers still coming up after a restart)
START_RETRY_S = 1.0


class SeriesState(StrEnum):
    RUNNING = "running"
    FINISHED = "finished"
    STOPPED = "stopped"
    FAILED = "failed"


class SeriesCreate(BaseModel):
    """``POST /api/series``: N runs of a net, one after another."""

    model_config = ConfigDict(extra="forbid")

    net_id: str = Field(min_length=1, max_length=200)
    runs: int = Field(ge=1, le=MAX_RUNS, description="how many runs, one after another")
    options: RunOptions = Field(
        default_factory=RunOptions,
        description="the options of every run (seed s: run k has seed s + k)",
    )


class SeriesRun(BaseModel):
    """One run of a series: its place in the series and its state now."""

    index: int = Field(ge=1)
    id: str
    state: str


class SeriesView(BaseModel):
    """A series as the API shows it."""

    id: str
    net_id: str
    state: SeriesState
    runs: int = Field(description="how many runs the series makes")
    finished: int = Field(description="runs of it that finished")
    current: str | None = Field(description="the run going on now (or the last one)")
    run_list: list[SeriesRun]
    options: RunOptions
    message: str | None
    created_at: float
    updated_at: float


class SeriesManager:
    """Creates, drives, stops and recovers series of runs.

    Args:
        store: the store (the ``series`` table is created in it).
        runs: the run manager that makes and drives each run.
    """

    def __init__(self, store: Store, runs: RunManager) -> None:
        self.table = SeriesTable(store)
        self.store = store
        self.runs = runs
        self.tasks: dict[str, asyncio.Task[None]] = {}
        self.shutting_down = False

    # ------------------------------------------------------------- views
    def view(self, series_id: str) -> SeriesView:
        return self._view(self.table.get(series_id))

    def list(self, net_id: str | None = None, state: str | None = None) -> list[SeriesView]:
        return [self._view(r) for r in self.table.list(net_id, state)]

    def _view(self, row: SeriesRow) -> SeriesView:
        run_list = []
        for k, run_id in enumerate(row.run_ids, start=1):
            try:
                state = self.store.get_run(run_id).state
            except Exception:  # a run deleted under the series
                state = "deleted"
            run_list.append(SeriesRun(index=k, id=run_id, state=state))
        return SeriesView(
            id=row.id,
            net_id=row.net_id,
            state=SeriesState(row.state),
            runs=row.total,
            finished=sum(r.state == RunState.FINISHED for r in run_list),
            current=row.run_ids[-1] if row.run_ids else None,
            run_list=run_list,
            options=RunOptions.model_validate(row.options),
            message=row.message,
            created_at=row.created_at,
            updated_at=row.updated_at,
        )

    # ----------------------------------------------------------- control
    async def create(self, body: SeriesCreate) -> SeriesView:
        """Create the series and its first run (refused at once, 4xx, when the
        run would be refused), then drive it in the background."""
        self.store.get_net(body.net_id)  # 404 for an unknown net
        row = self.table.create(body.net_id, body.runs, body.options.model_dump())
        try:
            self._new_run(row)
        except BaseException:
            self.table.set_state(row.id, SeriesState.FAILED, "its first run was refused")
            raise
        self._spawn(row.id)
        return self.view(row.id)

    def stop(self, series_id: str, who: str, why: str) -> SeriesView:
        """End the series: no further run, and its current run is stopped."""
        row = self.table.get(series_id)
        if row.state != SeriesState.RUNNING:
            raise StateConflict(
                f"series {series_id!r} is already {row.state}",
                element=f"series {series_id}",
            )
        note = f"stopped by {who}" + (f": {why}" if why else "")
        self.table.set_state(series_id, SeriesState.STOPPED, note)
        task = self.tasks.pop(series_id, None)
        if task is not None:
            task.cancel()
        if row.run_ids:
            current = self.store.get_run(row.run_ids[-1])
            if current.state not in FINAL:
                with contextlib.suppress(ServiceError):
                    self.runs.stop(current.id, who, why or "series stopped")
        return self.view(series_id)

    def recover(self) -> list[str]:
        """Go on with every series left running by the last shutdown (call
        with the event loop running, once the task servers are up)."""
        ids = [r.id for r in self.table.list(state=SeriesState.RUNNING)]
        for series_id in ids:
            self._spawn(series_id)
        if ids:
            log.info("series going on after a restart: %s", ", ".join(ids))
        return ids

    async def shutdown(self) -> None:
        """Stop driving (the series stay running in the store, to go on later)."""
        self.shutting_down = True
        tasks = list(self.tasks.values())
        self.tasks.clear()
        for t in tasks:
            t.cancel()
        for t in tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await t

    # ------------------------------------------------------------ driver
    def _spawn(self, series_id: str) -> None:
        if series_id not in self.tasks:
            self.tasks[series_id] = asyncio.get_running_loop().create_task(
                self._drive(series_id), name=f"series {series_id}"
            )

    def _new_run(self, row: SeriesRow) -> str:
        options = RunOptions.model_validate(row.options)
        k = len(row.run_ids)
        if options.seed is not None:
            options = options.model_copy(update={"seed": options.seed + k})
        run_id = self.runs.create(row.net_id, options).id
        run = self.store.get_run(run_id)
        self.store.set_run_options(
            run_id, {**run.options, "series": {"id": row.id, "index": k + 1, "of": row.total}}
        )
        self.table.add_run(row.id, run_id)
        return run_id

    async def _drive(self, series_id: str) -> None:
        try:
            await self._go_on(series_id)
        except asyncio.CancelledError:
            raise
        except Exception as err:  # reported on the series, never lost silently
            log.exception("series %s failed", series_id)
            self._end(series_id, SeriesState.FAILED, f"{type(err).__name__}: {err}")
        finally:
            if self.tasks.get(series_id) is asyncio.current_task():
                self.tasks.pop(series_id, None)

    def _end(self, series_id: str, state: SeriesState, message: str) -> None:
        if self.table.get(series_id).state == SeriesState.RUNNING:
            self.table.set_state(series_id, state, message)

    async def _go_on(self, series_id: str) -> None:
        while True:
            row = self.table.get(series_id)
            if row.state != SeriesState.RUNNING:
                return
            run = self.store.get_run(row.run_ids[-1]) if row.run_ids else None
            if run is None or run.state == RunState.FINISHED:
                if run is not None and len(row.run_ids) >= row.total:
                    self._end(series_id, SeriesState.FINISHED, f"{row.total} runs finished")
                    return
                self._new_run(row)
                continue
            if run.state in (RunState.STOPPED, RunState.FAILED):
                why = run.options.get("error") if run.state == RunState.FAILED else None
                self._end(
                    series_id,
                    SeriesState.STOPPED if run.state == RunState.STOPPED else SeriesState.FAILED,
                    f"run {len(row.run_ids)} of {row.total} ({run.id}) {run.state}"
                    + (f": {why}" if why else ""),
                )
                return
            startable = run.state in STARTABLE and run.id not in self.runs.live
            if startable and not await self._start(series_id, run.id):
                return
            live = self.runs.live.get(run.id)
            if live is not None and live.task is not None:
                # asyncio.wait, not await: cancelling the series must not cancel the run
                await asyncio.wait({live.task})
            elif self.store.get_run(run.id).state not in FINAL:
                await asyncio.sleep(0.2)  # starting elsewhere: look again shortly
            if self.shutting_down:
                return

    async def _start(self, series_id: str, run_id: str) -> bool:
        """Start (or resume) the series' current run; a run that cannot start
        yet (Unavailable: its task server is still coming up) is tried again."""
        for attempt in range(START_RETRIES):
            try:
                await self.runs.start(run_id)
                return True
            except ServiceError as err:
                if not isinstance(err, Unavailable) or attempt == START_RETRIES - 1:
                    self._end(series_id, SeriesState.FAILED, f"run {run_id}: {err.message}")
                    return False
            await asyncio.sleep(START_RETRY_S)
        return False

"""Runs: the executor wired to the store, the task servers and the learner.

A :class:`RunManager` owns every run of one service process. A run is a row
in the store (state, marking, last sequence number, options) plus its
append-only record stream; while it runs it also has a *live* executor
(:class:`~backend.executor.Interpreter` + :class:`~backend.executor.Driver`)
in the server's event loop.

Durability and order: the interpreter's records are collected as it emits
them and written, with the marking after them, the run state they imply and
the learner states they updated, in **one** store transaction (a *flush*),
scheduled right after the interpreter call that produced them and forced
before any operator command returns. Only then are they handed to the
listeners (the websocket hub): records are written before they are
broadcast, and what an HTTP call acknowledged is on disk.

Sequence numbers: the stored ``seq`` is 1-based and continues across
incarnations of a run (a resumed run gets a new interpreter whose records
are numbered after the stored ones), so ``?after=SEQ`` is exact.

Interrupted runs (docs/service.md): at start the manager marks runs left
``running`` or ``paused`` by a dead server as ``interrupted``. ``start`` or
``resume`` continues one from its stored marking with a new interpreter
(a new ``run_started`` record carries that marking, so replay stays exact).
Actions that were running when the server died are **re-dispatched**: their
tokens are still in the primitive-task places, and the task servers
cancelled the orphaned actions when the executor's connection dropped
(docs/taskserver-protocol.md), so each such token starts a fresh action
instance with a new request id (``<run>-<incarnation>:<n>``, never a
reused id a task server could answer from its idempotency cache).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import secrets
import time
from collections.abc import Callable
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, JsonValue

from backend.analysis.conflicts import never_enabled_together
from backend.executor import (
    ActionBackend,
    Driver,
    FirstActionPolicy,
    HighestReliabilityPolicy,
    Interpreter,
    LocationMap,
    RoutingBackend,
    SelectionPolicy,
    record_from_dict,
    replay_marking,
)
from backend.executor.interpreter import ServerResolver
from backend.executor.records import ActionStarted, Fired, Resumed, RunFinished
from backend.petri.compiled import CompiledNet
from backend.petri.document import NetDocument, document_from_dict
from backend.petri.errors import NetError
from backend.services.errors import Refused, StateConflict, Unavailable
from backend.services.learning_curve import LearningCurve, learning_curve
from backend.services.learning_policy import LearningPolicy, LearningView, NetLearners
from backend.services.run_views import (
    Breakpoints,
    MarkingAt,
    RunningAction,
    RunSummary,
    RunView,
    StateMsg,
)
from backend.services.runs_sim import SimulatedBackend
from backend.services.runs_state import (
    FINAL,
    LIVE,
    STARTABLE,
    IllegalMove,
    RunState,
    allowed,
    move,
    sources,
    state_after,
)
from backend.services.task_clients import task_server_clients
from backend.store import NotFound, RunRow, Store

log = logging.getLogger("rtm.runs")

Listener = Callable[[str, list[dict[str, JsonValue]], Callable[[], StateMsg]], None]
"""(run id, records just written, the state message on demand) -> None; must
not block."""

MAX_PAGE = 10_000


class RunOptions(BaseModel):
    """How a run executes (stored with the run)."""

    model_config = ConfigDict(extra="forbid")

    seed: int | None = Field(
        default=None,
        ge=0,
        le=2**63 - 1,
        description="seed of the action selection and simulated outcomes; "
        "absent: a fresh one, stored with the run",
    )
    policy: Literal["learned", "highest_reliability", "first"] = Field(
        default="learned",
        description="learned: the automaton of eqs. 8-10, shared by the net's runs",
    )
    backend: Literal["servers", "simulated"] = Field(
        default="servers",
        description="servers: the task servers of the location map; simulated: in process",
    )
    time_scale: float = Field(
        default=1.0, ge=0.0, le=1000.0, description="simulated durations = mean_duration_s * this"
    )
    accept_priority: bool = False
    max_firings: int = Field(default=10_000, ge=1, le=10_000_000)
    finish_on_dead: bool | None = Field(
        default=None, description="end at a dead marking (default: unless the net has a step place)"
    )
    exploration: float = Field(default=1.0, ge=0.0, le=100.0)
    step_mode: bool = Field(
        default=False,
        description="start held in step mode: every firing waits for a step (nets without a step place)",
    )


def _refused(err: NetError) -> Refused:
    return Refused(str(err), element=err.element, problem=err.problem)


def _stepping(live: LiveRun | None) -> dict[str, bool | int]:
    """Step mode of a run without a step place: held, and how many firings
    the operator has granted that have not happened yet."""
    if live is None or not live.interp.stepping:
        return {"stepping": False, "step_pending": 0}
    return {"stepping": True, "step_pending": live.interp.step_pending}


_STEP_FIELDS: dict[type[BaseModel], str] = {Fired: "step_pending", Resumed: "cleared_steps"}
"""Step-mode fields written only where they say something: the stored
records of runs that never step stay exactly as they were."""

DISPATCHED = ("dispatched", "running", "suspended")
"""Instance states of an action sent to its task server and not yet over."""


def _with_marking(doc: NetDocument, marking: dict[str, int]) -> NetDocument:
    """The document with ``marking`` as its initial marking."""
    data = doc.model_dump(mode="json")
    for p in data["net"]["places"]:
        p["initial_tokens"] = int(marking.get(p["id"], 0))
    return document_from_dict(data)


class LiveRun:
    """One executing incarnation of a run."""

    def __init__(
        self,
        manager: RunManager,
        row: RunRow,
        doc: NetDocument,
        start_doc: NetDocument,
        options: RunOptions,
        backend: ActionBackend,
        server_for: ServerResolver | None,
        incarnation: int,
    ) -> None:
        self.manager = manager
        self.id = row.id
        self.net_id = row.net_id
        self.revision = row.net_revision
        self.doc = doc
        self.base = row.last_seq
        self.last_seq = row.last_seq
        self.state = RunState.RUNNING
        self.pending: list[dict[str, JsonValue]] = []
        self.pending_state: RunState | None = None
        self.started_at: dict[str, float] = {}  # request id -> wall clock of action_started
        self.reason: str | None = None
        self.shutting_down = False
        self._scheduled = False
        self.learners: NetLearners | None = None
        if options.policy == "learned":
            self.learners = manager.learners_for(row.net_id, doc, options.exploration)
            policy: SelectionPolicy = LearningPolicy(self.learners)
        elif options.policy == "first":
            policy = FirstActionPolicy()
        else:
            policy = HighestReliabilityPolicy()
        finish_on_dead = options.finish_on_dead
        if finish_on_dead is None:
            finish_on_dead = doc.interpretation.step_place is None
        # t of a record is seconds after this CLOCK_MONOTONIC instant, which
        # other processes on the machine can read too (latency benchmarks).
        self.t_origin = time.monotonic()
        self.interp = Interpreter(
            start_doc,
            clock=lambda: time.monotonic() - self.t_origin,
            policy=policy,
            seed=options.seed or 0,  # filled at creation; 0 for runs stored before
            sink=self._sink,
            accept_priority=options.accept_priority,
            run_id=f"{row.id}-{incarnation}",
            server_for=server_for,
            max_firings=options.max_firings,
            finish_on_dead=finish_on_dead,
            exempt_conflicts=manager.exempt_conflicts(row.net_id, row.net_revision),
            start_stepping=options.step_mode,
            wall_clock=time.time,
            policy_name=options.policy,
        )
        bps = row.options.get("breakpoints", {})
        for t in bps.get("transitions", []):
            self.interp.set_breakpoint(transition=t)
        for p in bps.get("places", []):
            self.interp.set_breakpoint(place=p)
        self.driver = Driver(self.interp, backend)
        self.task: asyncio.Task[None] | None = None

    # ------------------------------------------------------------- records
    def _sink(self, record: BaseModel) -> None:
        d = record.model_dump(mode="json")
        d["seq"] = self.base + d["seq"] + 1
        sparse = _STEP_FIELDS.get(type(record))
        if sparse is not None and d.get(sparse) is None:
            del d[sparse]
        if isinstance(record, ActionStarted):
            self.started_at[record.request_id] = time.time()
        after = state_after(record, self.pending_state or self.state)
        if after is not (self.pending_state or self.state):
            self.pending_state = after
        if isinstance(record, RunFinished):
            self.reason = record.reason
        self.pending.append(d)
        if not self._scheduled:
            self._scheduled = True
            asyncio.get_running_loop().call_soon(self._scheduled_flush)

    def running(self) -> list[RunningAction]:
        """The actions on their task servers now, as the interpreter holds them."""
        return [
            RunningAction(
                place=i.place,
                action=i.action,
                server=i.server,
                request_id=i.request_id,
                started_at=self.started_at.get(i.request_id),
            )
            for i in self.interp.instances()
            if i.state in DISPATCHED
        ]

    def _scheduled_flush(self) -> None:
        self._scheduled = False
        self.flush()

    def flush(self) -> None:
        """Write pending records, marking, implied state and dirty learners in
        one transaction, then broadcast them."""
        dirty = self.learners is not None and self.learners.dirty
        if not self.pending and not dirty:
            return
        records = list(self.pending)
        learned = (
            [(self.net_id, t, self.learners.learners[t].to_dict()) for t in sorted(dirty)]
            if self.learners is not None
            else []
        )
        new_state = self.pending_state
        found = self.manager.store.append_records(
            self.id,
            records,
            self.interp.marking_dict(),
            learned=learned,
            state=None if new_state is None else new_state.value,
            state_from=() if new_state is None else sources(new_state),
        )
        # Forgotten only once written: a failed write is retried by the next flush.
        del self.pending[: len(records)]
        if self.learners is not None:
            self.learners.dirty.difference_update(t for _, t, _ in learned)
        if new_state is not None:
            self.pending_state = None
            if found is not None and allowed(found, new_state):
                self.state = new_state
            else:  # the store refused the move: its state stands
                log.error("run %s: %s -> %s refused by the lifecycle", self.id, found, new_state)
        if records:
            self.last_seq = records[-1]["seq"]
            self.manager.publish(self.id, records)


class RunManager:
    """Every run of the service: create, start, operator control, views.

    Args:
        store: the SQLite store.
        locations: returns the current location map (the local task servers
            the supervisor started, merged with the configured location file).
        connect_timeout_s: how long ``start`` waits for each task server.
    """

    def __init__(
        self,
        store: Store,
        locations: Callable[[], LocationMap] | None = None,
        connect_timeout_s: float = 3.0,
    ) -> None:
        self.store = store
        self.locations = locations or LocationMap
        self.connect_timeout_s = connect_timeout_s
        self.live: dict[str, LiveRun] = {}
        self.listeners: list[Listener] = []
        self._learners: dict[str, NetLearners] = {}
        self._docs: dict[tuple[str, int], tuple[NetDocument, CompiledNet]] = {}
        self._exempt: dict[tuple[str, int], frozenset[frozenset[str]]] = {}
        self._starting: set[str] = set()

    # ------------------------------------------------------------ plumbing
    def recover(self) -> list[str]:
        """Mark runs left running/paused by a dead server as interrupted."""
        ids = self.store.interrupt_active_runs(tuple(s.value for s in LIVE))
        if ids:
            log.warning("runs interrupted by the last shutdown: %s", ", ".join(ids))
        return ids

    def add_listener(self, listener: Listener) -> None:
        if listener not in self.listeners:
            self.listeners.append(listener)

    def publish(self, run_id: str, records: list[dict[str, JsonValue]]) -> None:
        if not self.listeners:
            return
        cached: list[StateMsg] = []

        def state() -> StateMsg:
            if not cached:
                cached.append(self.state_message(run_id))
            return cached[0]

        for listener in list(self.listeners):
            try:
                listener(run_id, records, state)
            except Exception:  # a listener bug must not stop the run
                log.exception("run listener failed")

    def _doc(self, net_id: str, revision: int) -> tuple[NetDocument, CompiledNet]:
        key = (net_id, revision)
        found = self._docs.get(key)
        if found is None:
            doc = document_from_dict(self.store.get_net(net_id, revision).document)
            found = self._docs[key] = (doc, CompiledNet.from_net(doc.net))
            if len(self._docs) > 256:
                self._docs.pop(next(iter(self._docs)))
        return found

    def document(self, net_id: str, revision: int) -> NetDocument:
        """The net document of a run's revision (validated once, then cached)."""
        return self._doc(net_id, revision)[0]

    def exempt_conflicts(self, net_id: str, revision: int) -> frozenset[frozenset[str]]:
        """Transition pairs of a net revision never enabled together from its
        m0 (one reachability search per revision, shared by the create-time
        check, the start and every incarnation; docs/execution.md)."""
        key = (net_id, revision)
        found = self._exempt.get(key)
        if found is None:
            found = self._exempt[key] = never_enabled_together(self._doc(net_id, revision)[0])
            if len(self._exempt) > 256:
                self._exempt.pop(next(iter(self._exempt)))
        return found

    def learners_for(self, net_id: str, doc: NetDocument, exploration: float = 1.0) -> NetLearners:
        """The learners shared by every run of ``net_id`` (loaded from the store)."""
        found = self._learners.get(net_id)
        if found is None or not found.matches(doc):
            found = NetLearners(net_id, doc, self.store.learned(net_id), exploration)
            self._learners[net_id] = found
        return found

    # ---------------------------------------------------------------- create
    def create(self, net_id: str, options: RunOptions) -> RunView:
        rec = self.store.get_net(net_id)
        doc, _ = self._doc(net_id, rec.revision)
        self._check(doc, options, self.exempt_conflicts(net_id, rec.revision))
        m0 = {p.id: p.initial_tokens for p in doc.net.places if p.initial_tokens}
        if options.seed is None:
            # One seed for every run made the learner's draws the same u in
            # every run: a fixed-seed series never explored (the Puma demo
            # from the monitor kept p(locate_avg1) = 1 untried for ever).
            options = options.model_copy(update={"seed": secrets.randbits(63)})
        row = self.store.create_run(
            net_id,
            rec.revision,
            m0,
            {**options.model_dump(), "breakpoints": {"transitions": [], "places": []}},
        )
        return self.view(row.id)

    def _check(
        self, doc: NetDocument, options: RunOptions, exempt: frozenset[frozenset[str]]
    ) -> None:
        """Refuse at once what the executor would refuse at start."""
        Interpreter(doc, accept_priority=options.accept_priority, exempt_conflicts=exempt)
        if options.backend == "servers" and doc.interpretation.primitive_tasks:
            try:
                self.locations().check(doc)
            except NetError as err:
                raise NetError(
                    err.element,
                    f"{err.problem}; start rtm serve with a location file that names it "
                    "(--locations), or run it on the simulated backend (the monitor's "
                    '"Actions on: simulated", "backend": "simulated" in the API)',
                ) from None

    # ----------------------------------------------------------------- start
    async def start(self, run_id: str) -> RunView:
        """Start a created run, or continue an interrupted one."""
        if run_id in self.live or run_id in self._starting:
            raise StateConflict(f"run {run_id!r} is already running", element=f"run {run_id}")
        row = self.store.get_run(run_id)
        if row.state not in STARTABLE:
            raise StateConflict(
                f"run {run_id!r} is {row.state}; only created or interrupted runs can start",
                element=f"run {run_id}",
            )
        options = RunOptions.model_validate(
            {k: v for k, v in row.options.items() if k in RunOptions.model_fields}
        )
        doc, _ = self._doc(row.net_id, row.net_revision)
        self._check(doc, options, self.exempt_conflicts(row.net_id, row.net_revision))
        start_doc = doc if row.state == RunState.CREATED else _with_marking(doc, row.marking)
        incarnation = int(row.options.get("incarnation", 0)) + 1
        backend, server_for = self._backend(doc, options)
        live = LiveRun(self, row, doc, start_doc, options, backend, server_for, incarnation)
        self._starting.add(run_id)
        try:
            try:
                await live.driver.connect()
            except ConnectionError as err:
                with contextlib.suppress(Exception):
                    await backend.close()
                raise Unavailable(
                    str(err),
                    element=f"task server {getattr(err, 'name', '?')}",
                    code="task_server_unreachable",
                ) from None
            self.store.set_run_options(run_id, {**row.options, "incarnation": incarnation})
            move(self.store, run_id, RunState.RUNNING)
            self.live[run_id] = live
        finally:
            self._starting.discard(run_id)
        live.task = asyncio.create_task(self._drive(live))
        started = asyncio.ensure_future(live.driver.started.wait())
        await asyncio.wait({live.task, started}, return_when=asyncio.FIRST_COMPLETED)
        started.cancel()
        live.flush()
        return self.view(run_id)

    def _backend(
        self, doc: NetDocument, options: RunOptions
    ) -> tuple[ActionBackend, ServerResolver | None]:
        if options.backend == "simulated":
            return SimulatedBackend(doc, options.seed or 0, options.time_scale), None
        locations = self.locations()
        clients = task_server_clients(doc, locations, self.connect_timeout_s)
        return RoutingBackend(clients), locations.server_for

    async def _drive(self, live: LiveRun) -> None:
        failure: str | None = None
        try:
            await live.driver.run(connect=False)
        except asyncio.CancelledError:
            if not live.shutting_down:
                failure = "the run's task was cancelled"
        except Exception as err:  # reported on the run, never lost silently
            log.exception("run %s failed", live.id)
            failure = f"{type(err).__name__}: {err}"
        finally:
            with contextlib.suppress(Exception):
                live.flush()
            self.live.pop(live.id, None)
            # A run that finished on its own just before stays finished.
            with contextlib.suppress(IllegalMove):
                if live.shutting_down:
                    move(self.store, live.id, RunState.INTERRUPTED)
                elif failure is not None:
                    row = self.store.get_run(live.id)
                    self.store.set_run_options(live.id, {**row.options, "error": failure})
                    move(self.store, live.id, RunState.FAILED)
            self.publish(live.id, [])

    async def shutdown(self) -> None:
        """Interrupt every live run (resumable after the next start)."""
        for live in list(self.live.values()):
            live.shutting_down = True
            if live.task is not None:
                live.task.cancel()
        for live in list(self.live.values()):
            if live.task is not None:
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await live.task

    # ------------------------------------------------------ operator control
    def _live(self, run_id: str, what: str) -> LiveRun:
        live = self.live.get(run_id)
        if live is None:
            state = self.store.get_run(run_id).state
            raise StateConflict(
                f"run {run_id!r} is {state}: {what} needs a running or paused run",
                element=f"run {run_id}",
            )
        return live

    def _operate(self, live: LiveRun, command: Callable[[], None]) -> RunView:
        try:
            command()
        except NetError as err:
            live.flush()
            raise _refused(err) from None
        live.flush()
        return self.view(live.id)

    def pause(self, run_id: str, who: str, why: str, suspend: bool = False) -> RunView:
        live = self._live(run_id, "pause")
        return self._operate(live, lambda: live.driver.pause(who=who, why=why, suspend=suspend))

    async def resume(self, run_id: str, who: str, why: str) -> RunView:
        if run_id not in self.live:
            row = self.store.get_run(run_id)
            if row.state in STARTABLE:
                return await self.start(run_id)
        live = self._live(run_id, "resume")
        return self._operate(live, lambda: live.driver.resume(who=who, why=why))

    def stop(self, run_id: str, who: str, why: str) -> RunView:
        live = self.live.get(run_id)
        if live is None:
            row = self.store.get_run(run_id)
            if row.state in FINAL:
                raise StateConflict(
                    f"run {run_id!r} is already {row.state}",
                    element=f"run {run_id}",
                )
            move(self.store, run_id, RunState.STOPPED)
            self.publish(run_id, [])
            return self.view(run_id)
        return self._operate(live, lambda: live.driver.stop(who=who, why=why))

    def clear_fences(self, run_id: str, request_id: str | None, who: str, why: str) -> RunView:
        """An operator lifts a fence (or all): the lost action is known gone."""
        live = self._live(run_id, "a fence clearing")
        fences = live.driver.fences
        if request_id is not None and request_id not in fences:
            known = ", ".join(sorted(fences)) or "none"
            raise _refused(NetError(f"request_id {request_id}", f"is not fenced (fenced: {known})"))

        def clear() -> None:
            live.driver.clear_fence(request_id, who=who, why=why)

        return self._operate(live, clear)

    def step(self, run_id: str, who: str, why: str = "step") -> RunView:
        """One step (docs/execution.md): a token into the net's step place,
        or, without one, hold the run and grant it one more firing."""
        live = self._live(run_id, "step")
        return self._operate(live, lambda: live.driver.step(who=who, why=why))

    def tokens(
        self, run_id: str, place: str, delta: int, who: str, why: str, force: bool = False
    ) -> RunView:
        live = self._live(run_id, "a token change")
        if delta > 0:
            return self._operate(
                live, lambda: live.driver.insert_tokens(place, delta, who=who, why=why, force=force)
            )
        return self._operate(
            live, lambda: live.driver.remove_tokens(place, -delta, who=who, why=why, force=force)
        )

    def breakpoint(self, run_id: str, element: str, enabled: bool) -> RunView:
        row = self.store.get_run(run_id)
        _, cn = self._doc(row.net_id, row.net_revision)
        if element in cn.transition_index:
            kind = "transitions"
        elif element in cn.place_index:
            kind = "places"
        else:
            raise NetError(f"element {element}", "no such place or transition in the run's net")
        bps = {k: list(v) for k, v in row.options.get("breakpoints", {}).items()}
        current = set(bps.get(kind, []))
        (current.add if enabled else current.discard)(element)
        bps[kind] = sorted(current)
        bps.setdefault("transitions", [])
        bps.setdefault("places", [])
        self.store.set_run_options(run_id, {**row.options, "breakpoints": bps})
        live = self.live.get(run_id)
        if live is not None:
            if kind == "transitions":
                live.interp.set_breakpoint(transition=element, on=enabled)
            else:
                live.interp.set_breakpoint(place=element, on=enabled)
        return self.view(run_id)

    # ------------------------------------------------------------------ views
    def _enabled(self, net_id: str, revision: int, marking: dict[str, int]) -> list[str]:
        """Transitions the marking enables (the firing rule without conditions)."""
        try:
            _, cn = self._doc(net_id, revision)
        except NotFound:
            return []
        vec = [int(marking.get(p, 0)) for p in cn.place_ids]
        mask = cn.enabled_mask(vec)
        return [t for t, ok in zip(cn.transition_ids, mask.tolist(), strict=True) if ok]

    def view(self, run_id: str) -> RunView:
        """The public view: state, marking, last seq, enabled, running actions."""
        live = self.live.get(run_id)
        if live is not None:
            live.flush()
        row = self.store.get_run(run_id)
        marking = live.interp.marking_dict() if live is not None else row.marking
        return RunView(
            **self._summary(row).model_dump(),
            marking=marking,
            enabled=self._enabled(row.net_id, row.net_revision, marking),
            running=live.running() if live is not None else [],
            paused=row.state == RunState.PAUSED,
            **_stepping(live),
            options={k: v for k, v in row.options.items() if k != "breakpoints"},
            breakpoints=Breakpoints.model_validate(row.options.get("breakpoints", {})),
            t_origin_monotonic=live.t_origin if live is not None else None,
        )

    def state_message(self, run_id: str) -> StateMsg:
        """The coalescable ``state`` websocket message of a run."""
        live = self.live.get(run_id)
        if live is not None:
            marking, state, last_seq = live.interp.marking_dict(), live.state.value, live.last_seq
            net_id, revision = live.net_id, live.revision
        else:
            row = self.store.get_run(run_id)
            marking, state, last_seq = row.marking, row.state, row.last_seq
            net_id, revision = row.net_id, row.net_revision
        return StateMsg(
            run_id=run_id,
            state=state,
            marking=marking,
            last_seq=last_seq,
            enabled=self._enabled(net_id, revision, marking),
            running=live.running() if live is not None else [],
            **_stepping(live),
        )

    @staticmethod
    def _summary(row: RunRow) -> RunSummary:
        return RunSummary.model_validate(row, from_attributes=True)

    def list(self, net_id: str | None = None) -> list[RunSummary]:
        return [self._summary(r) for r in self.store.list_runs(net_id)]

    def summary(self, run_id: str) -> RunSummary:
        """The run ``run_id`` without its marking; NotFound when there is none."""
        return self._summary(self.store.get_run(run_id))

    def records(self, run_id: str, after: int = 0, limit: int = 1000) -> list[dict[str, JsonValue]]:
        """Records after ``after`` (at most ``limit``, up to :data:`MAX_PAGE`),
        the live run's emitted ones written first."""
        self.flush(run_id)
        return self.stored_records(run_id, after=max(0, after), limit=max(1, min(limit, MAX_PAGE)))

    def flush(self, run_id: str) -> None:
        """Write what the live run ``run_id`` has emitted (on the event loop);
        a run that is not live has nothing pending."""
        live = self.live.get(run_id)
        if live is not None:
            live.flush()

    def stored_records(
        self, run_id: str, after: int = 0, limit: int = 1000, upto: int | None = None
    ) -> list[dict[str, JsonValue]]:
        """Records already in the store after ``after`` (and up to ``upto``),
        without a flush: for readers that get the newer ones from the
        listeners (the websocket hub) or flushed before (a replay or an
        export, which may run in a worker thread)."""
        return self.store.records(run_id, after=after, limit=limit, upto=upto)

    def marking_at(self, run_id: str, seq: int) -> MarkingAt:
        """The marking right after record ``seq``, rebuilt from the records
        alone (state equation, :func:`backend.executor.replay_marking`)."""
        row = self.store.get_run(run_id)
        if seq < 1 or seq > row.last_seq:
            raise NetError(f"seq {seq}", f"no such step (the run has steps 1..{row.last_seq})")
        doc, _ = self._doc(row.net_id, row.net_revision)
        records = [record_from_dict(r) for r in self.store.records(run_id, 0, 1 << 62, upto=seq)]
        marking = replay_marking(doc, records, seq)
        return MarkingAt(run_id=run_id, seq=seq, marking=dict(marking.items()))

    def reset_learning(self, net_id: str) -> LearningView:
        """Forget what the runs of ``net_id`` learned: every primitive task's
        learner starts again from its initial state (paper III.C: R_hat = 1,
        uniform p, n = 0), in memory and in the store; the fresh view.

        Raises:
            NotFound: no net ``net_id``.
            StateConflict: one of its runs is running or paused (its learner
                is in use).
        """
        rec = self.store.get_net(net_id)
        live = [r.id for r in self.store.list_runs(net_id) if r.state in LIVE]
        if live:
            raise StateConflict(
                f"net {net_id}: run {', '.join(live)} is live; stop it before resetting the learning",
                element=f"net {net_id}",
            )
        learners = self.learners_for(net_id, self._doc(net_id, rec.revision)[0])
        learners.reset()
        for owner, task, state in learners.take_dirty():
            self.store.save_learned(owner, task, state)
        return self.learning(net_id)

    def learning_curve(self, net_id: str, task: str | None, limit: int) -> LearningCurve:
        """p and R_hat of every alternative at each selection across the
        net's runs (:func:`backend.services.learning_curve.learning_curve`)."""
        return learning_curve(self.store, net_id, task, limit)

    def learning(self, net_id: str) -> LearningView:
        rec = self.store.get_net(net_id)
        doc, _ = self._doc(net_id, rec.revision)
        live = self._learners.get(net_id)
        if live is not None and live.matches(doc):
            return live.public()
        return NetLearners(net_id, doc, self.store.learned(net_id)).public()

"""The PN Executor's pure, deterministic core (paper II.B and IV).

Given the marking, the running primitive-action instances and the events
they reported, the :class:`Interpreter` decides which transitions fire. It
does no I/O: inputs are method calls (``action_started``, ``action_event``,
``action_finished``, operator commands), outputs are records sent to the
event sink and *effects* (:class:`Dispatch`, :class:`Cancel`,
:class:`Suspend`, :class:`Resume`) that a driver
(:mod:`backend.executor.driver`) carries out and drains with
:meth:`Interpreter.take_effects`.

The semantics, precisely (docs/execution.md has the long form):

* A token entering a primitive-task place starts one *action instance*: the
  selection policy picks a primitive action, a :class:`Dispatch` is emitted.
  Instances of a place are kept in arrival order, one per token.
* An event counts only when reported by an instance that is running (its
  request is dispatched and has not finished); any other event is recorded
  as ignored. The finished status adds the implicit event
  ``<place>.<status>`` when the net declares an event of that name.
* An instance can be consumed only once it has finished, and only by the
  transitions its status routes to (:mod:`backend.executor.tables`).
* A transition fires when the marking enables it (normal, inhibitor and
  strict capacity rule) and, for every input primitive-task place with arc
  weight w, the first w finished instances with an allowed status exist and
  the transition's condition holds over the union of their events. Firing
  consumes those instances with their events; events the condition does not
  mention are listed as ``unused_events`` in the firing record and dropped.
* Transitions fire one at a time, always the first fireable one in
  (priority descending, declaration order) order, until none is fireable.
* Step-by-step execution (paper IV: "step-by-step execution is possible"
  by token insertion in special places): a net's ``step_place`` gates the
  transitions it is an input of; a net without one gets a *virtual step
  place*, an input of every transition: ``step()`` holds the run (paused)
  and grants one firing, whose new primitive tasks are dispatched.
* The run ends at a declared goal marking (every listed place holds exactly
  the listed count), at a dead marking (nothing fireable, nothing running,
  not paused), when stopped, or when ``max_firings`` is reached.
"""

from __future__ import annotations

import heapq
import random
import time
import uuid
from collections.abc import Callable, Collection
from dataclasses import asdict, dataclass, field

from pydantic import BaseModel

from backend.executor import records as R
from backend.executor.exclusive_conditions import find_conflicts
from backend.executor.policy import HighestReliabilityPolicy, SelectionPolicy
from backend.executor.tables import STATUSES, ExecTables
from backend.petri.action_reports import ActionOutcome, ActionParameters
from backend.petri.document import NetDocument
from backend.petri.errors import NetError
from backend.petri.marking import Marking

ServerResolver = Callable[[str, str, str | None], str | None]
"""(place, action, declared location) -> task server name."""


class OperatorRefused(NetError):
    """An operator command the executor refuses (names the element and why)."""


@dataclass(frozen=True)
class Dispatch:
    """Effect: send this request to its task server."""

    request_id: str
    task: str
    action: str
    server: str | None
    parameters: ActionParameters


@dataclass(frozen=True)
class Cancel:
    """Effect: cancel a running request."""

    request_id: str
    server: str | None


@dataclass(frozen=True)
class Suspend:
    """Effect: ask the task server to suspend a running request."""

    request_id: str
    server: str | None


@dataclass(frozen=True)
class Resume:
    """Effect: resume a suspended request."""

    request_id: str
    server: str | None


Effect = Dispatch | Cancel | Suspend | Resume

ACTIVE = ("queued", "dispatched", "running", "suspended")


@dataclass
class Instance:
    """One running (or finished, not yet consumed) primitive action."""

    request_id: str
    place: str
    p: int
    action: str
    server: str | None
    parameters: ActionParameters
    selection: R.Selection | None = None
    state: str = "queued"
    events: dict[str, None] = field(default_factory=dict)
    status: str | None = None


class Interpreter:
    """Deterministic interpreted-Petri-net executor core.

    Args:
        doc: the net document (structure, interpretation, timing priorities).
        policy: chooses the primitive action for each token entering a
            primitive-task place; default :class:`HighestReliabilityPolicy`.
        seed: seeds the ``random.Random`` handed to the policy.
        sink: receives every record; default: records are kept in ``records``
            only when a :class:`~backend.executor.records.ListSink` is given.
        clock: returns seconds; records carry ``t = clock() - start``.
        accept_priority: accept non-exclusive conflicts, resolved by the
            declared priority order (GSPN priority, then declaration order).
        run_id: prefix of request ids (``<run_id>:<n>``); default a fresh
            random id, since task servers remember request ids.
        server_for: resolves the task server of an action; default the
            ``location`` declared with the action in the document.
        max_firings: end the run with reason ``limit`` after that many firings.
        finish_on_dead: end the run at a dead marking (headless runs); an
            interactive run keeps waiting for the operator instead.
        record_markings: put ``marking_after`` in every firing record.
        exempt_conflicts: pairs of transitions never enabled together at a
            marking reachable from m0 (the caller proves it, e.g. with
            :func:`backend.analysis.conflicts.never_enabled_together`):
            no choice between them, so no exclusivity is required.
        policy_name: the policy's name for ``run_started`` (e.g. ``learned``),
            so logs of the run say how it chose its actions.
        wall_clock: Unix time (e.g. ``time.time``); when given, ``run_started``
            carries the Unix time of t = 0 (``t_unix_origin``), which event
            logs and recordings need for absolute timestamps.
        start_stepping: on a net without a step place, start held in step
            mode (``paused``, why "step mode", no grant yet) right after the
            primitive tasks of m0 are dispatched, so the first firing already
            waits for a :meth:`step`.

    Raises:
        NetError: a non-exclusive conflict (unless accepted), or a transition
            whose condition uses events but has no primitive-task input.
    """

    def __init__(
        self,
        doc: NetDocument,
        *,
        policy: SelectionPolicy | None = None,
        seed: int = 0,
        sink: R.EventSink | None = None,
        clock: Callable[[], float] | None = None,
        accept_priority: bool = False,
        run_id: str | None = None,
        server_for: ServerResolver | None = None,
        max_firings: int | None = None,
        finish_on_dead: bool = True,
        record_markings: bool = False,
        exempt_conflicts: Collection[frozenset[str]] = (),
        start_stepping: bool = False,
        wall_clock: Callable[[], float] | None = None,
        policy_name: str | None = None,
    ) -> None:
        self.doc = doc
        self.tables = tb = ExecTables.from_document(doc)
        for j, tid in enumerate(tb.transition_ids):
            if tb.condition_events[j] and not tb.task_inputs[j]:
                raise NetError(
                    f"transition {tid}",
                    "its condition uses events but no input place is a primitive task, "
                    "so no event can ever reach it",
                )
        conflicts = find_conflicts(tb, exempt_conflicts)
        if conflicts and not accept_priority:
            c = conflicts[0]
            raise NetError(
                f"transitions {c.first}, {c.second}",
                c.describe() + "; make the conditions exclusive or accept the declared "
                "priority order (GSPN priority, then declaration order)",
            )
        self.accepted_conflicts = [[c.first, c.second] for c in conflicts]
        self.policy: SelectionPolicy = policy or HighestReliabilityPolicy()
        self.seed = seed
        self.rng = random.Random(seed)
        self._sink = sink or (lambda record: None)
        self._clock = clock or time.monotonic
        self._t0 = self._clock()
        # Task servers keep results by request id (idempotency), so ids must
        # never repeat across runs: a fresh random run id unless one is given.
        self.run_id = run_id or f"run-{uuid.uuid4().hex[:12]}"
        self._server_for = server_for or (lambda place, action, declared: declared)
        self.max_firings = max_firings
        self.finish_on_dead = finish_on_dead
        self.record_markings = record_markings
        self.declared_events = frozenset(doc.interpretation.events)
        self._m = list(tb.m0)
        self._instances: list[list[Instance]] = [[] for _ in tb.place_ids]
        self._by_id: dict[str, Instance] = {}
        self._heap: list[int] = []
        self._in_heap = bytearray(len(tb.transition_ids))
        self._effects: list[Effect] = []
        self._seq = 0
        self._n_requests = 0
        self.firings = 0
        self.paused = False
        self.finished: str | None = None
        self.started = False
        self.bp_transitions: set[str] = set()
        self.bp_places: set[str] = set()
        self._bp_pass: set[int] = set()
        self.stepping = False
        self.step_pending = 0
        self._start_stepping = start_stepping
        self._wall_clock = wall_clock
        self.policy_name = policy_name
        self.t_unix_origin: float | None = None
        self._granted = False

    # ------------------------------------------------------------------ output
    def _emit(self, cls: type[BaseModel], **fields: object) -> None:
        record = R.build_record(cls, {"seq": self._seq, "t": self._clock() - self._t0, **fields})
        self._seq += 1
        self._sink(record)

    def take_effects(self) -> list[Effect]:
        """Effects emitted since the last call, in order, for the driver."""
        out, self._effects = self._effects, []
        return out

    # ------------------------------------------------------------------- state
    @property
    def marking(self) -> Marking:
        return Marking({p: n for p, n in zip(self.tables.place_ids, self._m, strict=True) if n})

    def marking_dict(self) -> dict[str, int]:
        return {p: n for p, n in zip(self.tables.place_ids, self._m, strict=True) if n}

    def instances(self, place: str | None = None) -> list[Instance]:
        """Live instances (running, or finished and not yet consumed)."""
        if place is not None:
            return list(self._instances[self._place_index(place)])
        return [inst for group in self._instances for inst in group]

    def active_request_ids(self) -> list[str]:
        return [i.request_id for g in self._instances for i in g if i.state in ACTIVE]

    def _place_index(self, place: str) -> int:
        try:
            return self.tables.compiled.place_index[place]
        except KeyError:
            raise NetError(f"place {place}", "no such place") from None

    def _transition_index(self, transition: str) -> int:
        try:
            return self.tables.compiled.transition_index[transition]
        except KeyError:
            raise NetError(f"transition {transition}", "no such transition") from None

    # -------------------------------------------------------------- lifecycle
    def start(self) -> None:
        """Emit ``run_started``, dispatch the initial primitive tasks, settle."""
        if self.started:
            raise OperatorRefused("run", "already started")
        self.started = True
        if self._wall_clock is not None:
            self.t_unix_origin = self._wall_clock() - (self._clock() - self._t0)
        self._emit(
            R.RunStarted,
            t_unix_origin=self.t_unix_origin,
            policy=self.policy_name,
            run_id=self.run_id,
            net=self.doc.name,
            seed=self.seed,
            marking=self.marking_dict(),
            accepted_conflicts=self.accepted_conflicts,
        )
        for i, n in enumerate(self._m):
            if self.tables.tasks[i] is not None:
                for _ in range(n):
                    self._new_instance(i)
        if self._start_stepping and self.tables.step_place is None:
            self._pause("operator", "step mode from the start", False)
            self.stepping = True
        for j in range(len(self.tables.transition_ids)):
            self._push(j)
        self._settle()

    def _new_instance(self, i: int) -> None:
        task = self.tables.tasks[i]
        assert task is not None
        place = self.tables.place_ids[i]
        name, selection = self.policy.choose(place, task.actions, self.rng)
        action = next((a for a in task.actions if a.name == name), None)
        if action is None:
            raise NetError(f"primitive task {place}", f"policy chose unknown action {name!r}")
        self._n_requests += 1
        inst = Instance(
            request_id=f"{self.run_id}:{self._n_requests}",
            place=place,
            p=i,
            action=name,
            server=self._server_for(place, name, action.location),
            parameters=dict(action.parameters),
            selection=selection,
        )
        self._instances[i].append(inst)
        self._by_id[inst.request_id] = inst
        if not self.paused or self._granted:
            self._dispatch(inst)

    def _dispatch(self, inst: Instance) -> None:
        inst.state = "dispatched"
        self._emit(
            R.Dispatched,
            place=inst.place,
            action=inst.action,
            server=inst.server,
            request_id=inst.request_id,
            parameters=inst.parameters,
            selection=inst.selection,
        )
        self._effects.append(
            Dispatch(inst.request_id, inst.place, inst.action, inst.server, inst.parameters)
        )

    def _push(self, j: int) -> None:
        if not self._in_heap[j]:
            self._in_heap[j] = 1
            heapq.heappush(self._heap, self.tables.rank[j])

    def _push_adjacent(self, i: int) -> None:
        for j in self.tables.adjacent[i]:
            self._push(j)

    # ------------------------------------------------------------ firing rule
    def _fireable(self, j: int) -> list[Instance] | None:
        """The instances t_j would consume if it fires now, or None."""
        tb, m = self.tables, self._m
        if not tb.compiled.enabled(m, j):  # the compiled net's firing rule
            return None
        chosen: list[Instance] = []
        for i, w, allowed in tb.task_inputs[j]:
            picked = 0
            for inst in self._instances[i]:
                if inst.status is not None and inst.status in allowed:
                    chosen.append(inst)
                    picked += 1
                    if picked == w:
                        break
            if picked < w:
                return None
        cond = tb.conditions[j]
        if cond is not None:
            seen: dict[str, None] = {}
            for inst in chosen:
                seen.update(inst.events)
            if not cond.evaluate(seen.keys()):
                return None
        return chosen

    def _fire(self, j: int, chosen: list[Instance], step_pending: int | None = None) -> None:
        tb, m = self.tables, self._m
        for i, d in tb.delta[j]:
            m[i] += d
        seen: dict[str, None] = {}
        for inst in chosen:
            seen.update(inst.events)
            self._instances[inst.p].remove(inst)
            del self._by_id[inst.request_id]
        used = tb.condition_events[j]
        self.firings += 1
        self._emit(
            R.Fired,
            transition=tb.transition_ids[j],
            consumed=[inst.request_id for inst in chosen],
            events=sorted(seen),
            unused_events=sorted(e for e in seen if e not in used),
            marking_after=self.marking_dict() if self.record_markings else None,
            step_pending=step_pending,
        )
        if self.bp_places and step_pending is None:
            outputs = {tb.place_ids[i] for i in tb.compiled.post_csr.row(j)[0].tolist()}
            entered = sorted(p for p in self.bp_places if p in outputs)
            if entered:
                # Pause before the new primitive tasks start: they are queued.
                self._emit(R.BreakpointHit, transition=None, place=entered[0])
                self._pause("breakpoint", f"breakpoint on place {entered[0]}", False)
        for i, w in tb.post_tasks[j]:
            for _ in range(w):
                self._new_instance(i)
        for i, _ in tb.delta[j]:
            self._push_adjacent(i)
        for i, _ in tb.pre[j]:
            self._push_adjacent(i)  # consumed instances may unblock later ones
        self._push(j)

    def _settle(self) -> None:
        tb = self.tables
        while self._heap and (not self.paused or self.step_pending) and self.finished is None:
            j = tb.order[heapq.heappop(self._heap)]
            self._in_heap[j] = 0
            chosen = self._fireable(j)
            if chosen is None:
                continue
            if self.paused:
                # A firing granted by a virtual step: the operator chose to
                # let exactly this one fire, so breakpoints do not hold it,
                # and what it starts is dispatched although the run is held.
                self.step_pending -= 1
                self._bp_pass.discard(j)
                self._granted = True
                try:
                    self._fire(j, chosen, self.step_pending)
                finally:
                    self._granted = False
                if self._goal_reached():
                    self._finish("goal")
                elif self.max_firings is not None and self.firings >= self.max_firings:
                    self._finish("limit")
                continue
            tid = tb.transition_ids[j]
            if tid in self.bp_transitions and j not in self._bp_pass:
                self._push(j)
                self._bp_pass.add(j)
                self._emit(R.BreakpointHit, transition=tid, place=None)
                self._pause("breakpoint", f"breakpoint on transition {tid}", False)
                return
            self._bp_pass.discard(j)
            self._fire(j, chosen)
            if self._goal_reached():
                self._finish("goal")
                return
            if self.max_firings is not None and self.firings >= self.max_firings:
                self._finish("limit")
                return
            if self.paused:  # a place breakpoint was hit by that firing
                return
        if self.finished is None and not self._heap and not self.paused:
            if self._goal_reached():
                self._finish("goal")
            elif self.finish_on_dead and not any(
                inst.state in ACTIVE for g in self._instances for inst in g
            ):
                self._finish("dead")
        elif self.finished is None and self.stepping:
            # Stepping holds the firings, not the run: a goal marking (an
            # operator's insertion) ends it, and so does a dead marking, but
            # only a truly dead one: a transition waiting for its grant is not.
            if self._goal_reached():
                self._finish("goal")
            elif self.finish_on_dead and self.is_dead():
                self._finish("dead")

    def _goal_reached(self) -> bool:
        goal = self.tables.goal
        if goal is None:
            return False
        m = self._m
        return all(m[i] == n for i, n in goal)

    def is_dead(self) -> bool:
        """Nothing can fire and no action is running: only the operator can help."""
        return not any(
            self._fireable(j) is not None for j in range(len(self.tables.transition_ids))
        ) and not any(inst.state in ACTIVE for g in self._instances for inst in g)

    def _finish(self, reason: str) -> None:
        for rid in self.active_request_ids():
            inst = self._by_id[rid]
            if inst.state != "queued":
                self._effects.append(Cancel(rid, inst.server))
            self._drop(inst, f"run finished ({reason})")
        self.finished = reason
        self.stepping = False
        self.step_pending = 0
        self._emit(R.RunFinished, reason=reason, marking=self.marking_dict(), firings=self.firings)

    def _drop(self, inst: Instance, reason: str) -> None:
        """Forget an instance (its token stays unless the caller removes it)."""
        inst.state = "cancelled"
        self._emit(
            R.ActionCancelled,
            place=inst.place,
            request_id=inst.request_id,
            reason=reason,
            dropped_events=list(inst.events),
        )

    # ------------------------------------------------------- action reports
    def action_started(self, request_id: str) -> None:
        if self.finished is not None:
            return
        inst = self._by_id.get(request_id)
        if inst is None or inst.state not in ("dispatched", "running"):
            return
        inst.state = "running"
        self._emit(R.ActionStarted, place=inst.place, request_id=request_id)

    def action_event(self, request_id: str, event: str) -> None:
        """An event reported by the action instance ``request_id``."""
        if self.finished is not None:
            return
        inst = self._by_id.get(request_id)
        place = inst.place if inst else None
        if inst is None:
            ignored = "no running action with this request id"
        elif inst.state not in ("dispatched", "running", "suspended"):
            ignored = (
                "action already finished"
                if inst.status is not None
                else "action not dispatched yet"
            )
        elif event not in self.declared_events:
            ignored = "undeclared event"
        else:
            inst.events[event] = None
            self._emit(R.EventRecord, place=place, request_id=request_id, event=event)
            return
        self._emit(
            R.EventRecord,
            place=place,
            request_id=request_id,
            event=event,
            ignored=True,
            reason=ignored,
        )

    def action_finished(self, request_id: str, outcome: ActionOutcome) -> None:
        """The action instance ended with ``outcome.status`` (success, failure, error)."""
        if self.finished is not None:
            return
        status = outcome.status
        if status not in STATUSES:
            raise ValueError(f"request {request_id}: unknown status {status!r}")
        inst = self._by_id.get(request_id)
        if inst is None or inst.state not in ("dispatched", "running", "suspended"):
            self._emit(
                R.ActionFinished,
                place=inst.place if inst else None,
                request_id=request_id,
                action=inst.action if inst else None,
                **asdict(outcome),
                ignored=True,
            )
            return
        inst.state = "finished"
        inst.status = status
        implicit = f"{inst.place}.{status}"
        if implicit in self.declared_events:
            inst.events[implicit] = None
        self._emit(
            R.ActionFinished,
            place=inst.place,
            request_id=request_id,
            action=inst.action,
            **asdict(outcome),
        )
        self.policy.update(inst.place, inst.action, status, outcome.cost)
        for j in self.tables.outputs[inst.p]:
            self._push(j)
        self._settle()

    # ------------------------------------------------------ operator control
    def insert_tokens(
        self, place: str, n: int = 1, *, who: str, why: str, force: bool = False
    ) -> None:
        """Add ``n`` tokens to a control place (any place with ``force``).

        Raises:
            OperatorRefused: not a control place without force, capacity
                exceeded, n < 1, or the run is over.
        """
        i = self._check_operator(place, n, force)
        cap = self.tables.capacity[i]
        if cap >= 0 and self._m[i] + n > cap:
            raise OperatorRefused(
                f"place {place}", f"{n} more token(s) would exceed its capacity {cap}"
            )
        self._m[i] += n
        self._emit(R.TokenChanged, place=place, delta=n, who=who, why=why, forced=force)
        if self.tables.tasks[i] is not None:
            for _ in range(n):
                self._new_instance(i)
        self._push_adjacent(i)
        self._settle()

    def remove_tokens(
        self, place: str, n: int = 1, *, who: str, why: str, force: bool = False
    ) -> None:
        """Remove ``n`` tokens; on a primitive-task place (forced) the newest
        instances are dropped and their running actions cancelled."""
        i = self._check_operator(place, n, force)
        if self._m[i] < n:
            raise OperatorRefused(
                f"place {place}", f"holds {self._m[i]} token(s), cannot remove {n}"
            )
        self._m[i] -= n
        self._emit(R.TokenChanged, place=place, delta=-n, who=who, why=why, forced=force)
        for _ in range(n if self.tables.tasks[i] is not None else 0):
            inst = self._instances[i].pop()
            del self._by_id[inst.request_id]
            if inst.state in ("dispatched", "running", "suspended"):
                self._effects.append(Cancel(inst.request_id, inst.server))
            self._drop(inst, f"token removed by {who}")
        self._push_adjacent(i)
        self._settle()

    def _check_operator(self, place: str, n: int, force: bool) -> int:
        if self.finished is not None:
            raise OperatorRefused("run", f"already finished ({self.finished})")
        i = self._place_index(place)
        if n < 1:
            raise OperatorRefused(f"place {place}", "token count must be at least 1")
        if not self.tables.control[i] and not force:
            raise OperatorRefused(
                f"place {place}", "not a control place; token changes there need force=True"
            )
        return i

    def step(self, *, who: str, why: str = "step") -> None:
        """One step of step-by-step execution (paper IV).

        With the net's ``step_place``: one token into it, so one transition it
        gates fires. Without one: a *virtual step place*, an input of every
        transition. A running run is paused first (``paused``, why "step
        mode"); then one firing is granted (``step_granted`` with the pending
        count). Grants accumulate; each is spent on the first fireable
        transition in the usual order, as soon as there is one, and the
        primitive tasks that firing starts are dispatched (tasks queued
        before stay queued until ``resume``, which also drops unspent grants).

        Raises:
            OperatorRefused: the run has not started or is over.
        """
        sp = self.tables.step_place
        if sp is not None:
            self.insert_tokens(self.tables.place_ids[sp], 1, who=who, why=why)
            return
        if not self.started:
            raise OperatorRefused("run", "not started yet; start it before stepping")
        if self.finished is not None:
            raise OperatorRefused("run", f"already finished ({self.finished})")
        if not self.paused:
            self._pause(who, "step mode", False)
        self.stepping = True
        self.step_pending += 1
        self._emit(R.StepGranted, who=who, why=why, pending=self.step_pending)
        self._settle()

    def pause(self, *, who: str, why: str, suspend: bool = False) -> None:
        """No new firings or dispatches; with ``suspend`` running actions are
        asked to suspend (where their task server supports it)."""
        if self.finished is not None or self.paused:
            return
        self._pause(who, why, suspend)

    def _pause(self, who: str, why: str, suspend: bool) -> None:
        self.paused = True
        self._suspended = suspend
        self._emit(R.Paused, who=who, why=why, suspend=suspend)
        if suspend:
            for g in self._instances:
                for inst in g:
                    if inst.state in ("dispatched", "running"):
                        inst.state = "suspended"
                        self._effects.append(Suspend(inst.request_id, inst.server))

    def resume(self, *, who: str, why: str) -> None:
        if self.finished is not None or not self.paused:
            return
        self.paused = False
        cleared = self.step_pending if self.stepping else None
        self.stepping = False
        self.step_pending = 0
        self._emit(R.Resumed, who=who, why=why, cleared_steps=cleared)
        for g in self._instances:
            for inst in g:
                if inst.state == "suspended":
                    inst.state = "running"
                    self._effects.append(Resume(inst.request_id, inst.server))
                elif inst.state == "queued":
                    self._dispatch(inst)
        self._settle()

    def note_fence(
        self,
        request_id: str,
        *,
        server: str | None,
        resources: list[str],
        message: str | None,
    ) -> None:
        """Record that a request's server was lost and the request is fenced.

        Only a record: the marking is unchanged (the request's status comes
        later, as for any other request); the driver holds the dispatches.
        """
        if self.finished is not None:
            return
        inst = self._by_id.get(request_id)
        self._emit(
            R.ActionFenced,
            place=inst.place if inst else None,
            request_id=request_id,
            server=server,
            resources=resources,
            message=message,
        )

    def note_fence_cleared(
        self, request_id: str, *, server: str | None, who: str, why: str
    ) -> None:
        """Record that a fence was lifted (its server confirmed, or an operator)."""
        if self.finished is not None:
            return
        self._emit(R.FenceCleared, request_id=request_id, server=server, who=who, why=why)

    def stop(self, *, who: str, why: str) -> None:
        """Cancel every running action and end the run (reason ``stopped``)."""
        if self.finished is not None:
            return
        active = [
            i
            for g in self._instances
            for i in g
            if i.state in ("dispatched", "running", "suspended")
        ]
        self._emit(R.Stopped, who=who, why=why, cancelled=[i.request_id for i in active])
        self._finish("stopped")

    def set_breakpoint(
        self, *, transition: str | None = None, place: str | None = None, on: bool = True
    ) -> None:
        """Pause before ``transition`` fires / after a token enters ``place``."""
        if transition is not None:
            self._transition_index(transition)
            (self.bp_transitions.add if on else self.bp_transitions.discard)(transition)
        if place is not None:
            self._place_index(place)
            (self.bp_places.add if on else self.bp_places.discard)(place)

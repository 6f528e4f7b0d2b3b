"""A simulated action backend: primitive actions played in process.

For nets whose actions have no task server (the paper's Fig. 1), for demos
and for benchmarks. Each request "runs" for the action's declared
``mean_duration_s`` (times ``time_scale``; 0 when none is declared), then
ends with ``success`` with probability equal to its a-priori reliability
(eqs. (1)-(4)), else ``failure`` -- or ``error`` when the task declares only
error exits. A success reports the events of a satisfying assignment of the
condition of the first transition its success routes to, so the net can
proceed. Draws come from a ``random.Random`` seeded from the run's seed (a
stream apart from the selection's): a simulated run is reproducible.
"""

from __future__ import annotations

import asyncio
import contextlib
import random
from collections.abc import Collection, Mapping

from backend.executor import ActionListener, ActionOutcome, status_targets
from backend.petri.action_reports import ActionRequest
from backend.petri.conditions import Expr, satisfying_assignment
from backend.petri.document import NetDocument
from backend.services.learning_policy import a_priori_figures


class SimulatedBackend:
    """``ActionBackend`` that plays actions with asyncio timers."""

    def __init__(self, doc: NetDocument, seed: int = 0, time_scale: float = 1.0) -> None:
        # Not Random(seed): the interpreter's selection uses that one, and the
        # same stream would correlate the choice of an action with its outcome.
        self.rng = random.Random(f"simulated-outcomes-{seed}")
        self.time_scale = time_scale
        self._listener: ActionListener | None = None
        self._tasks: dict[str, asyncio.Task[None]] = {}
        prior = a_priori_figures(doc)
        conditions = doc.conditions()
        net = doc.net
        self._spec: dict[tuple[str, str], tuple[float, float, str, list[str], list[str]]] = {}
        for task in doc.interpretation.primitive_tasks:
            outputs = tuple(
                a.target for a in net.arcs if a.source == task.place and a.kind.value == "normal"
            )
            targets = status_targets(task, outputs)
            unsuccessful = "failure"
            if not task.failure_transitions and task.error_transitions:
                unsuccessful = "error"
            events = _events_for(outputs, targets["success"], conditions)
            # An unsuccessful end reports its exit's events too (the Puma net's
            # error exit waits for object_not_found), else the run went dead.
            failed = _events_for(outputs, targets[unsuccessful], conditions)
            rel = {name: r for name, r, _ in prior.get(task.place, [])}
            for a in task.actions:
                self._spec[(task.place, a.name)] = (
                    (a.mean_duration_s or 0.0) * time_scale,
                    rel.get(a.name, a.reliability),
                    unsuccessful,
                    events,
                    failed,
                )

    async def start(self, listener: ActionListener) -> None:
        self._listener = listener

    async def submit(self, request: ActionRequest) -> None:
        spec = self._spec.get((request.task, request.action))
        if spec is None:
            raise ConnectionError(f"no simulated action {request.action!r} in {request.task!r}")
        # Draw at dispatch, in dispatch order, so the outcome sequence depends on
        # the seed only, not on how the timers interleave.
        ok = self.rng.random() < spec[1]
        self._tasks[request.request_id] = asyncio.create_task(
            self._play(request.request_id, spec, ok)
        )

    async def _play(
        self, rid: str, spec: tuple[float, float, str, list[str], list[str]], ok: bool
    ) -> None:
        lst = self._listener
        assert lst is not None
        duration, _, unsuccessful, events, failed = spec
        lst.action_started(rid)
        await asyncio.sleep(duration)
        self._tasks.pop(rid, None)
        for e in events if ok else failed:
            lst.action_event(rid, e)
        status = "success" if ok else unsuccessful
        lst.action_finished(rid, ActionOutcome(status, duration, message="simulated"))

    async def cancel(self, request_id: str) -> None:
        task = self._tasks.pop(request_id, None)
        if task is not None:
            task.cancel()

    async def suspend(self, request_id: str) -> bool:
        return False

    async def resume(self, request_id: str) -> bool:
        return False

    async def close(self) -> None:
        for task in list(self._tasks.values()):
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
        self._tasks.clear()


def _events_for(
    outputs: tuple[str, ...], exits: Collection[str], conditions: Mapping[str, Expr]
) -> list[str]:
    """The events of a satisfying assignment of the condition of the first
    of ``outputs`` among ``exits`` (none when no condition can hold)."""
    for t in outputs:
        if t in exits:
            found = satisfying_assignment(conditions[t])
            if found is not None:
                return sorted(e for e, v in found.items() if v)
    return []

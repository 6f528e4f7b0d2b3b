"""The learning automaton (paper III.C, eqs. 8-10) as the executor's
selection policy, with its state shared by every run of a net and persisted.

Each primitive task of a net has one :class:`~backend.learning.ActionLearner`
whose costs C_i are the a-priori figures of eqs. (1)-(4)
(:func:`backend.analysis.cost.all_action_figures`) and whose rho is the
paper's default 1 / max C (III.A). The learners of a net live in one
:class:`NetLearners`, shared by all its runs, so repeated runs converge; every
update marks the task dirty and the run manager writes the dirty states in
the same store transaction as the ``action_finished`` record that caused them.
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping, Sequence

from pydantic import BaseModel, Field, JsonValue

from backend.analysis.cost import all_action_figures
from backend.executor import Choice, Selection
from backend.learning import ActionLearner, Draw, LearningError
from backend.learning.automaton import TaskState
from backend.petri.document import NetDocument
from backend.petri.errors import NetError
from backend.petri.interpretation import PrimitiveAction


def a_priori_figures(doc: NetDocument) -> dict[str, list[tuple[str, float, float]]]:
    """task -> [(action, R, C)] by eqs. (1)-(4); the declared figures when the
    trial tables cannot be evaluated (the run still needs a learner)."""
    try:
        figs = all_action_figures(doc)
        return {t: [(f.action, f.reliability, f.cost) for f in fs] for t, fs in figs.items()}
    except NetError:
        return {
            t.place: [(a.name, a.reliability, a.cost) for a in t.actions]
            for t in doc.interpretation.primitive_tasks
        }


class ActionLearning(BaseModel):
    """One alternative of a task: the a-priori R, C and J = 1 - R + rho C of
    eq. (5) beside the learned R_hat (eq. 8), J_hat = 1 - R_hat + rho C,
    n_i, errors and p_i (eq. 9)."""

    name: str
    reliability: float = Field(description="a-priori R, eqs. (1)-(4)")
    cost: float = Field(description="a-priori C, eqs. (1)-(4)")
    J: float = Field(description="1 - R + rho C, eq. (5)")
    estimate: float = Field(description="R_hat, eq. (8)")
    J_hat: float = Field(description="1 - R_hat + rho C")
    trials: int
    errors: int
    probability: float = Field(description="p, eq. (9)")


class TaskLearning(BaseModel):
    """A primitive task's learner: n = sum n_i, the action of highest p."""

    steps: int
    best: str
    actions: list[ActionLearning]


class LearningView(BaseModel):
    """``GET /api/nets/{id}/learning``: rho and every primitive task's learner."""

    net_id: str
    rho: float
    tasks: dict[str, TaskLearning]


class NetLearners:
    """The learners of every primitive task of one net.

    Args:
        net_id: the net, the key of its rows in the ``learned`` table.
        doc: the net document (its primitive tasks and their actions).
        stored: task -> state saved earlier (``ActionLearner.to_dict``); a
            state whose actions no longer match the net is started afresh.
        exploration: c of the learner's decaying exploration.
    """

    def __init__(
        self,
        net_id: str,
        doc: NetDocument,
        stored: Mapping[str, TaskState | dict[str, JsonValue]] | None = None,
        exploration: float = 1.0,
    ) -> None:
        self.net_id = net_id
        self.figures = a_priori_figures(doc)
        self.rho = default_rho_of(self.figures)
        self.learners: dict[str, ActionLearner] = {}
        self.dirty: set[str] = set()
        stored = stored or {}
        for task, rows in self.figures.items():
            names = [r[0] for r in rows]
            learner = None
            if task in stored:
                try:
                    learner = ActionLearner.from_dict(stored[task])
                except LearningError:
                    learner = None
                if learner is not None and not self._fits(learner, rows):
                    learner = None
            if learner is None:
                learner = ActionLearner(
                    task, names, [r[2] for r in rows], self.rho, exploration=exploration
                )
            self.learners[task] = learner

    def _fits(self, learner: ActionLearner, rows: list[tuple[str, float, float]]) -> bool:
        """Whether a saved learner is one of this net as it is now: the same
        actions, and the costs and rho its eq. (9) goes on with (an edited
        cost would otherwise be shown in J but not learned with)."""
        return (
            list(learner.actions) == [r[0] for r in rows]
            and all(
                math.isclose(c, r[2], rel_tol=1e-12)
                for c, r in zip(learner.costs, rows, strict=True)
            )
            and math.isclose(learner.rho, self.rho, rel_tol=1e-12)
        )

    def matches(self, doc: NetDocument) -> bool:
        """Whether ``doc`` has the same tasks, actions and costs as these learners."""
        figures = a_priori_figures(doc)
        if set(figures) != set(self.learners) or default_rho_of(figures) != self.rho:
            return False
        return all(self._fits(self.learners[t], rows) for t, rows in figures.items())

    def reset(self) -> None:
        """Start every task's learner afresh (initial estimates 1.0, uniform
        p, no trials: the state before eq. 8 ever ran), keeping its
        exploration, and mark them all dirty so the next write replaces the
        stored states. Runs look learners up per call, so later ones see it."""
        for task, old in self.learners.items():
            rows = self.figures[task]
            self.learners[task] = ActionLearner(
                task,
                [r[0] for r in rows],
                [r[2] for r in rows],
                self.rho,
                exploration=old.exploration,
            )
        self.dirty = set(self.learners)

    def take_dirty(self) -> list[tuple[str, str, TaskState]]:
        """(net id, task, state) of every task updated since the last call."""
        out = [(self.net_id, t, self.learners[t].to_dict()) for t in sorted(self.dirty)]
        self.dirty.clear()
        return out

    def public(self) -> LearningView:
        """Estimates and probabilities per primitive task and action, with the
        a-priori R, C and J = 1 - R + rho C of eq. (5) beside the learned
        J_hat = 1 - R_hat + rho C."""
        tasks = {}
        for task, learner in self.learners.items():
            prior = {name: (r, c) for name, r, c in self.figures[task]}
            j_hat = learner.cost_estimates()
            tasks[task] = TaskLearning(
                steps=learner.steps,
                best=learner.best_action(),
                actions=[
                    ActionLearning(
                        name=name,
                        reliability=prior[name][0],
                        cost=prior[name][1],
                        J=1.0 - prior[name][0] + self.rho * prior[name][1],
                        estimate=learner.estimates[i],
                        J_hat=j_hat[i],
                        trials=learner.trials[i],
                        errors=learner.errors[i],
                        probability=learner.probabilities[i],
                    )
                    for i, name in enumerate(learner.actions)
                ],
            )
        return LearningView(net_id=self.net_id, rho=self.rho, tasks=tasks)


_NO_LEARNER = Selection(
    policy="learned", draw="fixed", reason="no learner for this task: the first declared action"
)


def selection_of(
    d: Draw, actions: Sequence[str], steps: int, estimates: Sequence[float]
) -> Selection:
    """The dispatch record's account of one draw of the automaton: p (eq. 9)
    and lambda (eq. 10, the point p moves towards) of every alternative at
    that moment, eps_n, and whether the action came from the exploration
    share (uniform) or from p."""
    p = dict(zip(actions, d.probabilities, strict=True))
    winners = [a for a, lam in zip(actions, d.target, strict=True) if lam > 0.0]
    if d.explored:
        reason = (
            f"exploration draw (eps = {d.epsilon:.3f}: uniform over the {len(actions)} "
            f"alternatives); p({d.action}) = {p[d.action]:.3f}"
        )
    else:
        reason = f"drawn from p: p({d.action}) = {p[d.action]:.3f} (eps = {d.epsilon:.3f})"
    reason += f"; eq. (10) target {', '.join(winners)}"
    return Selection.model_construct(
        policy="learned",
        draw="exploration" if d.explored else "probability",
        reason=reason,
        epsilon=d.epsilon,
        steps=steps,
        probabilities=p,
        estimates=dict(zip(actions, estimates, strict=True)),
        sampled=dict(zip(actions, d.sampled, strict=True)),
        target=dict(zip(actions, d.target, strict=True)),
    )


def default_rho_of(figures: dict[str, list[tuple[str, float, float]]]) -> float:
    """rho = 1 / max C over every primitive action (paper III.A), as
    :func:`backend.analysis.cost.default_rho`, on (action, R, C) rows."""
    top = max((c for rows in figures.values() for _, _, c in rows), default=0.0)
    return 1.0 / top if top > 0 else 0.0


class LearningPolicy:
    """:class:`~backend.executor.SelectionPolicy` backed by :class:`NetLearners`.

    ``choose`` samples the learner's distribution with the interpreter's
    seeded ``random.Random`` (so a run is reproducible from its seed and the
    stored state); ``update`` applies eqs. (8)-(10) and marks the task dirty.
    """

    def __init__(self, learners: NetLearners) -> None:
        self.net = learners

    def choose(
        self, task_place: str, actions: Sequence[PrimitiveAction], rng: random.Random
    ) -> Choice:
        learner = self.net.learners.get(task_place)
        if learner is None:
            return Choice(actions[0].name, _NO_LEARNER)
        steps, estimates = learner.steps, learner.estimates
        d = learner.draw(rng)  # type: ignore[arg-type]  # needs only .random()
        return Choice(d.action, selection_of(d, learner.actions, steps, estimates))

    def update(
        self, task_place: str, action_name: str, status: str, measured_cost: float | None
    ) -> None:
        learner = self.net.learners.get(task_place)
        if learner is None or action_name not in learner.actions:
            return
        learner.update(action_name, status)
        self.net.dirty.add(task_place)

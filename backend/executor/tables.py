"""The net document compiled for execution: plain-int index tables.

The structural firing rule is the compiled net's
(:meth:`~backend.petri.compiled.CompiledNet.enabled`, on its arc tables of
Python ints, which beat numpy calls for one transition at a time); these
tables add what execution needs on top, in the same index order: task
instances, conditions, status routing, the firing order.

Status routing (paper II.B and III.B: success, failure, error): for a
primitive task at place p and a finished status s, the transitions that may
consume the instance are ``target(s)``:

* the task's declared group for s (``success_transitions``,
  ``failure_transitions`` or ``error_transitions``) when it is not empty;
* for failure with no failure group, the success group ("task execution may
  proceed along the normal execution branch");
* otherwise the output transitions of p listed in no group.
"""

from __future__ import annotations

from dataclasses import dataclass

from backend.petri.compiled import CompiledNet
from backend.petri.conditions import Const, Expr
from backend.petri.document import NetDocument
from backend.petri.interpretation import PrimitiveTask
from backend.petri.net import PlaceRole

STATUSES = ("success", "failure", "error")


def status_targets(task: PrimitiveTask, outputs: tuple[str, ...]) -> dict[str, frozenset[str]]:
    """Transitions that may consume an instance finished with each status."""
    groups = {
        "success": frozenset(task.success_transitions),
        "failure": frozenset(task.failure_transitions),
        "error": frozenset(task.error_transitions),
    }
    unlisted = frozenset(outputs) - groups["success"] - groups["failure"] - groups["error"]
    targets: dict[str, frozenset[str]] = {}
    for s in STATUSES:
        if groups[s]:
            targets[s] = groups[s]
        elif s == "failure" and groups["success"]:
            targets[s] = groups["success"]
        else:
            targets[s] = unlisted
    return targets


@dataclass(frozen=True, eq=False)
class ExecTables:
    """Index tables of one net document, built once per run (``from_document``)."""

    doc: NetDocument
    compiled: CompiledNet
    place_ids: tuple[str, ...]
    transition_ids: tuple[str, ...]
    m0: tuple[int, ...]
    capacity: tuple[int, ...]
    pre: tuple[tuple[tuple[int, int], ...], ...]
    delta: tuple[tuple[tuple[int, int], ...], ...]
    post_tasks: tuple[tuple[tuple[int, int], ...], ...]
    task_inputs: tuple[tuple[tuple[int, int, frozenset[str]], ...], ...]
    conditions: tuple[Expr | None, ...]
    condition_events: tuple[frozenset[str], ...]
    adjacent: tuple[tuple[int, ...], ...]
    outputs: tuple[tuple[int, ...], ...]
    order: tuple[int, ...]
    rank: tuple[int, ...]
    tasks: tuple[PrimitiveTask | None, ...]
    control: tuple[bool, ...]
    goal: tuple[tuple[int, int], ...] | None
    step_place: int | None

    @classmethod
    def from_document(cls, doc: NetDocument) -> ExecTables:
        net = doc.net
        cn = CompiledNet.from_net(net)
        P, T = cn.n_places, cn.n_transitions
        capacity = tuple(int(c) for c in cn.capacity)
        interp = doc.interpretation
        by_place = {task.place: task for task in interp.primitive_tasks}
        tasks = tuple(by_place.get(p) for p in cn.place_ids)
        targets: list[dict[str, frozenset[str]] | None] = [
            status_targets(task, net.output_transitions(task.place)) if task else None
            for task in tasks
        ]
        parsed = doc.conditions()
        pre, delta, post_tasks, task_inputs = [], [], [], []
        conditions: list[Expr | None] = []
        condition_events: list[frozenset[str]] = []
        adjacent: list[set[int]] = [set() for _ in range(P)]
        outputs: list[list[int]] = [[] for _ in range(P)]
        arcs = cn.arc_pairs  # the kernel's firing rule, as Python ints
        post_all = cn.post_csr.pairs()
        for j, tid in enumerate(cn.transition_ids):
            pre_j, inh_j, post_j = arcs.pre[j], arcs.inhibit[j], post_all[j]
            pre.append(pre_j)
            delta.append(arcs.delta[j])
            post_tasks.append(tuple((i, w) for i, w in post_j if tasks[i] is not None))
            ins = []
            for i, w in pre_j:
                tg = targets[i]
                if tg is not None:
                    allowed = frozenset(s for s in STATUSES if tid in tg[s])
                    ins.append((i, w, allowed))
            task_inputs.append(tuple(ins))
            expr = parsed[tid]
            trivially_true = isinstance(expr, Const) and expr.value
            conditions.append(None if trivially_true else expr)
            condition_events.append(expr.events())
            for i, _ in (*pre_j, *inh_j, *post_j):
                adjacent[i].add(j)
            for i, _ in pre_j:
                outputs[i].append(j)
        priority = [
            doc.timing.transitions[t].priority if t in doc.timing.transitions else 1
            for t in cn.transition_ids
        ]
        # Higher GSPN priority first, then declaration order: the one
        # deterministic order the executor fires in.
        order = tuple(sorted(range(T), key=lambda j: (-priority[j], j)))
        rank = [0] * T
        for r, j in enumerate(order):
            rank[j] = r
        pi = cn.place_index
        goal = (
            None
            if interp.goal_marking is None
            else tuple((pi[p], n) for p, n in sorted(interp.goal_marking.items()))
        )
        return cls(
            doc=doc,
            compiled=cn,
            place_ids=cn.place_ids,
            transition_ids=cn.transition_ids,
            m0=tuple(int(x) for x in cn.m0),
            capacity=capacity,
            pre=tuple(pre),
            delta=tuple(delta),
            post_tasks=tuple(post_tasks),
            task_inputs=tuple(task_inputs),
            conditions=tuple(conditions),
            condition_events=tuple(condition_events),
            adjacent=tuple(tuple(sorted(a)) for a in adjacent),
            outputs=tuple(tuple(o) for o in outputs),
            order=order,
            rank=tuple(rank),
            tasks=tasks,
            control=tuple(p.role is PlaceRole.CONTROL for p in net.places),
            goal=goal,
            step_place=None if interp.step_place is None else pi[interp.step_place],
        )

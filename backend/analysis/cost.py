"""Reliability, cost and the cost function J (paper III.A-B, eqs. 1-7).

Primitive actions (eqs. (1)-(4), after Lima and Saridis 1996): from a table
of trials over problem elements f in F, each with R(phi, f) and
cost(phi, f), the element used is

    f* = argmin_f { R(phi, f) : R(phi, f) >= R_d }             (2)

(the lowest reliability that still meets the target R_d; ties go to the
cheaper element, then to the first listed), and C(phi) = cost(phi, f*),
R(phi) = R(phi, f*) (eqs. (3), (4)). An action without trials uses its own
``cost`` and ``reliability``.

    J = 1 - R + rho * C,  rho = 1 / max_{a in A} C(a) unless given   (5)

(rho = 0 when every cost is 0: the cost then carries no information).

Strings (eqs. (6), (7)), bracketed sub-strings first:

    R(pi1 || pi2) = R(pi1) R(pi2),      C(pi1 || pi2) = max{C(pi1), C(pi2)}
    R(pi1 ... pin) = prod R(pii),       C(pi1 ... pin) = (1/n) sum C(pii)

A primitive task takes the figures of its actions under a policy: ``best``
(the action of minimum J, first on ties) or ``learned`` (the expectation
of R and C under selection probabilities p_i, e.g. a saved learning state).
Resource states count in eq. (7) with R = 1, C = 0 (paper III.B).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Literal

from backend.analysis.language import (
    Language,
    Macro,
    Node,
    Par,
    Symbol,
    TaskString,
    generate_language,
    to_data,
)
from backend.analysis.reduction import ReducedNet, reduce_concurrency
from backend.petri.document import NetDocument
from backend.petri.errors import NetError
from backend.petri.interpretation import PrimitiveAction, PrimitiveTask

Policy = Literal["best", "learned"]

# Probabilities of a learned policy must sum to 1 within this tolerance.
_SUM_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Figures:
    """Reliability R and cost C of an action, a task or a string."""

    reliability: float
    cost: float

    def cost_function(self, rho: float) -> float:
        """J of eq. (5)."""
        return cost_function(self.reliability, self.cost, rho)


@dataclass(frozen=True)
class ActionFigures:
    """R and C of one primitive action (eqs. (1)-(4)).

    Attributes:
        task: the primitive task's place.
        action: the action's name.
        reliability: R(phi) = R(phi, f*), or the action's own reliability.
        cost: C(phi) = cost(phi, f*), or the action's own cost.
        element: f*, None when the action has no trials.
    """

    task: str
    action: str
    reliability: float
    cost: float
    element: str | None = None

    @property
    def figures(self) -> Figures:
        return Figures(self.reliability, self.cost)


def cost_function(reliability: float, cost: float, rho: float) -> float:
    """J = 1 - R + rho * C, eq. (5).

    >>> cost_function(0.9, 4.0, 0.25)
    1.1
    """
    return 1.0 - reliability + rho * cost


def action_figures(task: PrimitiveTask, action: PrimitiveAction) -> ActionFigures:
    """R and C of ``action`` by eqs. (1)-(4).

    Raises:
        NetError: trials without R_d, duplicate problem elements, non-finite
            costs, or no element meeting R_d; the message names the action.
    """
    where = f"primitive action {action.name} of {task.place}"
    if not action.trials:
        if not math.isfinite(action.cost):
            raise NetError(where, f"cost must be finite, got {action.cost!r}")
        return ActionFigures(task.place, action.name, action.reliability, action.cost)
    r_d = task.required_reliability
    if r_d is None:
        raise NetError(
            where,
            "has a trial table but its primitive task gives no required_reliability "
            "R_d, needed to choose f* by eq. (2)",
        )
    seen: set[str] = set()
    for trial in action.trials:
        if trial.element in seen:
            raise NetError(where, f"problem element {trial.element!r} appears twice in the trials")
        seen.add(trial.element)
        if not math.isfinite(trial.cost):
            raise NetError(where, f"cost of problem element {trial.element!r} must be finite")
    meeting = [t for t in action.trials if t.reliability >= r_d]
    if not meeting:
        best = max(t.reliability for t in action.trials)
        raise NetError(
            where,
            f"no problem element meets R_d = {r_d!r} (highest reliability in the trials: {best!r})",
        )
    chosen = min(meeting, key=lambda t: (t.reliability, t.cost))  # min keeps the first on ties
    return ActionFigures(task.place, action.name, chosen.reliability, chosen.cost, chosen.element)


def task_action_figures(task: PrimitiveTask) -> tuple[ActionFigures, ...]:
    """Figures of every action of ``task``.

    The trial tables of one primitive task are over the same data set F
    (paper III.A: "F, a data set representative of the task at hand"), so
    actions with trials must list the same problem elements.
    """
    element_sets = {
        a.name: frozenset(t.element for t in a.trials) for a in task.actions if a.trials
    }
    if len(set(element_sets.values())) > 1:
        first, *rest = element_sets.items()
        other = next(kv for kv in rest if kv[1] != first[1])
        raise NetError(
            f"primitive task {task.place}",
            f"trial tables of {first[0]} and {other[0]} are over different problem elements "
            f"({', '.join(sorted(first[1] ^ other[1]))} not in both)",
        )
    return tuple(action_figures(task, a) for a in task.actions)


def all_action_figures(doc: NetDocument) -> dict[str, tuple[ActionFigures, ...]]:
    """Figures of every primitive action of the net, per primitive task."""
    return {t.place: task_action_figures(t) for t in doc.interpretation.primitive_tasks}


def default_rho(figures: Iterable[ActionFigures]) -> float:
    """rho = 1 / max_{a in A} C(a) (paper III.A); 0 when every cost is 0."""
    top = max((f.cost for f in figures), default=0.0)
    return 1.0 / top if top > 0 else 0.0


def check_rho(rho: float) -> float:
    if isinstance(rho, bool) or not isinstance(rho, int | float) or not math.isfinite(rho):
        raise NetError("rho", f"must be a finite number, got {rho!r}")
    if rho < 0:
        raise NetError("rho", f"must be >= 0, got {rho!r}")
    return float(rho)


def task_figures(
    actions: tuple[ActionFigures, ...],
    rho: float,
    policy: Policy = "best",
    probabilities: Mapping[str, float] | None = None,
) -> tuple[Figures, str | None]:
    """Figures of a primitive task from its actions under ``policy``.

    Returns:
        (figures, the chosen action for ``best``, else None).

    Raises:
        NetError: unknown policy, or learned probabilities that do not match
            the actions or do not form a distribution.
    """
    if not actions:
        raise NetError("primitive task", "has no primitive actions")
    task = actions[0].task
    if policy == "best":
        chosen = min(actions, key=lambda a: a.figures.cost_function(rho))
        return chosen.figures, chosen.action
    if policy != "learned":
        raise NetError("policy", f"unknown policy {policy!r} (best or learned)")
    where = f"learned probabilities of {task}"
    if probabilities is None:
        raise NetError(where, "missing: the learned policy needs a learning state")
    names = [a.action for a in actions]
    if set(probabilities) != set(names):
        raise NetError(
            where,
            f"are for actions {', '.join(sorted(probabilities))}, but the net has "
            f"{', '.join(sorted(names))}",
        )
    p = [float(probabilities[n]) for n in names]
    if any(not math.isfinite(x) or x < 0 for x in p) or abs(sum(p) - 1.0) > _SUM_TOLERANCE:
        raise NetError(where, f"do not form a probability distribution (sum {sum(p)!r})")
    r = sum(pi * a.reliability for pi, a in zip(p, actions, strict=True))
    c = sum(pi * a.cost for pi, a in zip(p, actions, strict=True))
    return Figures(r, c), None


def propagate(node: Node, leaf: Callable[[Symbol], Figures]) -> Figures:
    """R and C of a string by eqs. (6) and (7), bracketed sub-strings first.

    Args:
        node: the string (or a macro-place's string).
        leaf: figures of a primitive-task symbol.

    >>> f = {"a": Figures(0.9, 2.0), "b": Figures(0.8, 4.0)}
    >>> propagate(Par((Symbol("a"), Symbol("b"))), lambda s: f[s.place])
    Figures(reliability=0.7200000000000001, cost=4.0)
    >>> propagate(Seq((Symbol("a"), Symbol("b"))), lambda s: f[s.place])
    Figures(reliability=0.7200000000000001, cost=3.0)
    """
    if isinstance(node, Symbol):
        return leaf(node) if node.kind == "task" else Figures(1.0, 0.0)
    if isinstance(node, Macro):
        return propagate(node.body, leaf)
    parts = [propagate(item, leaf) for item in node.items]
    r = math.prod(f.reliability for f in parts)
    if isinstance(node, Par):
        return Figures(r, max(f.cost for f in parts))  # eq. (6)
    return Figures(r, sum(f.cost for f in parts) / len(parts))  # eq. (7)


@dataclass(frozen=True)
class StringEvaluation:
    string: TaskString
    figures: Figures
    cost_function: float

    def to_dict(self, tree: bool = False) -> dict[str, object]:
        """JSON-able row; ``tree`` adds the structured string (Seq/Par/Macro)."""
        row: dict[str, object] = {
            "string": self.string.text,
            "compact": self.string.compact,
            "R": self.figures.reliability,
            "C": self.figures.cost,
            "J": self.cost_function,
            "truncated": self.string.truncated,
            "transitions": list(self.string.transitions),
        }
        if tree:
            row["tree"] = to_data(self.string.expr)
        return row


@dataclass(frozen=True)
class Evaluation:
    """The strings ranked by J (ascending; ties keep the tree order)."""

    strings: tuple[StringEvaluation, ...]
    rho: float
    policy: Policy
    tasks: dict[str, tuple[Figures, str | None]]
    actions: dict[str, tuple[ActionFigures, ...]]
    reduced: ReducedNet
    language: Language

    @property
    def best(self) -> StringEvaluation | None:
        """The optimal task: the complete string of least J.

        A truncated string is a prefix cut by the cycle bound, not a word of
        the task language (it never reaches a terminal marking), so it is
        ranked but named best only when every string is truncated.
        """
        for s in self.strings:
            if not s.string.truncated:
                return s
        return self.strings[0] if self.strings else None


def evaluate_document(
    doc: NetDocument,
    rho: float | None = None,
    cycle_bound: int = 2,
    policy: Policy = "best",
    probabilities: Mapping[str, Mapping[str, float]] | None = None,
    max_strings: int = 10_000,
) -> Evaluation:
    """Reduce, list the task language, and rank its strings by J.

    Args:
        doc: the net document.
        rho: weight of eq. (5); default 1 / max cost over all primitive actions.
        cycle_bound: see :func:`~backend.analysis.language.generate_language`.
        policy: ``best`` or ``learned``.
        probabilities: task -> action -> p_i, for ``learned``.
        max_strings: bound on the number of strings.

    Raises:
        NetError: bad tables, bad policy input, irreducible concurrency, or a
            primitive-task place of a string without primitive actions.
    """
    actions = all_action_figures(doc)
    rho = default_rho(f for fs in actions.values() for f in fs) if rho is None else check_rho(rho)
    if policy not in ("best", "learned"):
        raise NetError("policy", f"unknown policy {policy!r} (best or learned)")
    if policy == "learned" and probabilities is None:
        raise NetError("policy learned", "needs the probabilities of a learning state")
    tasks: dict[str, tuple[Figures, str | None]] = {}
    for place, figs in actions.items():
        p = None
        if policy == "learned":
            assert probabilities is not None
            if place not in probabilities:
                raise NetError(f"learned probabilities of {place}", "missing from the state")
            p = probabilities[place]
        tasks[place] = task_figures(figs, rho, policy, p)
    reduced = reduce_concurrency(doc)
    language = generate_language(reduced, cycle_bound=cycle_bound, max_strings=max_strings)

    def leaf(sym: Symbol) -> Figures:
        if sym.place not in tasks:
            raise NetError(
                f"place {sym.place}",
                "is a primitive-task place without primitive actions in the interpretation; "
                "its reliability and cost are unknown",
            )
        return tasks[sym.place][0]

    rows = []
    for s in language.strings:
        f = propagate(s.expr, leaf)
        rows.append(StringEvaluation(s, f, f.cost_function(rho)))
    ranked = tuple(sorted(rows, key=lambda e: e.cost_function))  # stable: tree order on ties
    return Evaluation(ranked, rho, policy, tasks, actions, reduced, language)

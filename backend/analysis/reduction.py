"""Reduce concurrent branches to macro-places (paper II.A, III.B, Fig. 1 b).

The paper restricts the language to nets whose transitions have one output
place; "more general Petri nets can be reduced to those in this class, by
using macro-places to represent task branches running concurrently". Here:

* A *fork* is a transition with two or more primitive-task output places
  (outputs to resource places are releases, not concurrency).
* From each output place a branch is followed forward over primitive-task
  places. A place with several output transitions is a conflict: each
  transition is an alternative, and its condition is one of the conditions
  that *select* the branch. A transition with several primitive-task input
  places is a *join*: the branch waits there.
* A combination of one alternative per branch is closed by a join whose
  primitive-task inputs are exactly the places the branches end in. Nested
  forks inside a branch close the same way when they can (their join is
  theirs alone), else they stay open and join with the outer branches, as
  t3's branches p5, p6 join p4 at t4 in Fig. 1 a).
* Each closed combination becomes one macro-place between an entry
  transition (the fork's inputs; its condition is the conjunction of the
  fork's condition and of the selecting conditions) and an exit transition
  (the join's condition and outputs). Ids follow Fig. 1 b): the entry is the
  fork id followed by the selecting transitions' numbers (t1 + t3 -> t13),
  the exit the join id followed by them (t4 + t3 -> t43); a macro-place
  takes the next free ``p<n>`` id and is named with its selecting condition.

Combinations whose branches cannot meet (a branch leaves the primitive
tasks, dies, or loops, e.g. into error recovery) are not represented in the
reduced net; they are listed in ``ReducedNet.dropped``. A fork with no
closable combination, a branch place fed from outside the branches, arc
weights above 1 or initial tokens inside the branches are errors
(:class:`NetError`): such nets are outside the class the paper reduces.

Only primitive-task places make forks and joins; resource and control
places (a released camera, an operator's start token, a step place read by
every transition) never do. Resource arcs of transitions inside the branches are folded into
the entry (net consumption) and exit (net production) transitions.
"""

from __future__ import annotations

import itertools
import re
from collections import deque
from dataclasses import dataclass, field

from backend.analysis.task_expr import Macro, Node, Par, Symbol, seq
from backend.petri.conditions import And, Const, Expr, parse_condition
from backend.petri.document import NetDocument
from backend.petri.errors import NetError
from backend.petri.net import Arc, ArcKind, PetriNet, Place, PlaceRole, Transition

MAX_ALTERNATIVES = 10_000


@dataclass(frozen=True)
class DroppedCombination:
    """A combination of branch alternatives that does not reach a join."""

    fork: str
    branches: tuple[str, ...]
    choices: tuple[str, ...]
    reason: str


@dataclass(frozen=True)
class ReducedNet:
    """The net in the paper's restricted class.

    Attributes:
        net: the reduced structure (macro-places have role primitive_task).
        conditions: transition id -> condition text, for the reduced net.
        task_places: the primitive-task places of the original net still present.
        macros: macro-place id -> :class:`Macro` (its condition and string).
        origin: new transition id -> (fork or join, *selecting transitions).
        dropped: combinations left out of the reduced net.
    """

    net: PetriNet
    conditions: dict[str, str]
    task_places: frozenset[str]
    macros: dict[str, Macro] = field(default_factory=dict)
    origin: dict[str, tuple[str, ...]] = field(default_factory=dict)
    dropped: tuple[DroppedCombination, ...] = ()


@dataclass(frozen=True)
class _Alt:
    expr: Node | None
    ends: frozenset[str]
    choices: tuple[str, ...]
    transitions: frozenset[str]
    places: frozenset[str]
    escaped: str | None = None


class _Graph:
    """Arc lookups over the current net, with primitive-task places marked."""

    def __init__(self, net: PetriNet, tasks: frozenset[str]) -> None:
        self.net = net
        self.tasks = tasks
        self.pre: dict[str, dict[str, int]] = {t: {} for t in net.transition_ids}
        self.post: dict[str, dict[str, int]] = {t: {} for t in net.transition_ids}
        self.inhib: dict[str, dict[str, int]] = {t: {} for t in net.transition_ids}
        self.outs: dict[str, list[str]] = {p: [] for p in net.place_ids}
        self.ins: dict[str, list[str]] = {p: [] for p in net.place_ids}
        for a in net.arcs:
            if a.kind is ArcKind.INHIBITOR:
                self.inhib[a.target][a.source] = a.weight
            elif a.source in self.pre:
                self.post[a.source][a.target] = a.weight
                self.ins[a.target].append(a.source)
            else:
                self.pre[a.target][a.source] = a.weight
                self.outs[a.source].append(a.target)

    def pre_t(self, t: str) -> dict[str, int]:
        return {p: w for p, w in self.pre[t].items() if p in self.tasks}

    def post_t(self, t: str) -> dict[str, int]:
        return {p: w for p, w in self.post[t].items() if p in self.tasks}


class _Parser:
    def __init__(self, g: _Graph, fork: str, macros: dict[str, Macro]) -> None:
        self.g = g
        self.fork = fork
        self.macros = macros
        self.count = 0

    def _bump(self, n: int = 1) -> None:
        self.count += n
        if self.count > MAX_ALTERNATIVES:
            raise NetError(
                f"transition {self.fork}",
                f"more than {MAX_ALTERNATIVES} branch alternatives; too many to reduce",
            )

    def _unit_weights(self, t: str) -> None:
        for p, w in {**self.g.pre_t(t), **self.g.post_t(t)}.items():
            if w != 1:
                raise NetError(
                    f"transition {t}",
                    f"arc weight {w} with primitive-task place {p} inside the concurrent "
                    f"branches of {self.fork}; only weight 1 can be reduced",
                )

    def branch(self, p: str, path: frozenset[str]) -> list[_Alt]:
        sym: Node = self.macros.get(p) or Symbol(p)
        if p in path:
            return [_Alt(sym, frozenset(), (), frozenset(), frozenset(), f"cycle through {p}")]
        outs = self.g.outs[p]
        if not outs:
            return [_Alt(sym, frozenset(), (), frozenset(), frozenset({p}), f"{p} is a dead end")]
        path = path | {p}
        alts: list[_Alt] = []
        waits = False
        choice = len(outs) > 1
        for t in outs:
            if len(self.g.pre_t(t)) > 1:
                waits = True
                continue
            self._unit_weights(t)
            chosen = (t,) if choice else ()
            for a in self.after(t, path):
                self._bump()
                alts.append(
                    _Alt(
                        seq(sym, a.expr),
                        a.ends,
                        chosen + a.choices,
                        a.transitions | {t},
                        a.places | {p},
                        a.escaped,
                    )
                )
        if waits:
            alts.insert(0, _Alt(sym, frozenset({p}), (), frozenset(), frozenset({p})))
        return alts

    def closing_joins(self, ends: frozenset[str]) -> list[str]:
        candidates = {t for p in ends for t in self.g.outs[p]}
        found = []
        for t in self.g.net.transition_ids:  # net order keeps the result deterministic
            if t in candidates and frozenset(self.g.pre_t(t)) == ends:
                self._unit_weights(t)
                found.append(t)
        return found

    def combine(self, t: str, path: frozenset[str]) -> list[tuple[tuple[_Alt, ...], _Alt]]:
        """All combinations of the branches forked by ``t``, each with its
        merged (open) alternative."""
        starts = list(self.g.post_t(t))
        per_branch = [self.branch(q, path) for q in starts]
        out = []
        for combo in itertools.product(*per_branch):
            self._bump()
            escaped = next((a.escaped for a in combo if a.escaped), None)
            ends: frozenset[str] = frozenset()
            for a in combo:
                if ends & a.ends and escaped is None:
                    escaped = f"two branches end in {', '.join(sorted(ends & a.ends))}"
                ends |= a.ends
            merged = _Alt(
                Par(tuple(a.expr for a in combo if a.expr is not None)),
                ends,
                tuple(c for a in combo for c in a.choices),
                frozenset().union(*(a.transitions for a in combo)),
                frozenset().union(*(a.places for a in combo)),
                escaped,
            )
            out.append((combo, merged))
        return out

    def after(self, t: str, path: frozenset[str]) -> list[_Alt]:
        post = list(self.g.post_t(t))
        empty = frozenset()
        if not post:
            return [_Alt(None, empty, (), empty, empty, f"{t} leaves the primitive tasks")]
        if len(post) == 1:
            return self.branch(post[0], path)
        alts: list[_Alt] = []
        for _combo, m in self.combine(t, path):
            if m.escaped:
                alts.append(m)
                continue
            joins = self.closing_joins(m.ends)
            if not joins:  # stays open: joins with the outer branches
                alts.append(m)
                continue
            for tj in joins:
                for a in self.after(tj, path | m.places):
                    self._bump()
                    alts.append(
                        _Alt(
                            seq(m.expr, a.expr),
                            a.ends,
                            m.choices + a.choices,
                            m.transitions | a.transitions | {tj},
                            m.places | a.places,
                            a.escaped,
                        )
                    )
        return alts


def _condition(parts: list[str | None]) -> str:
    exprs: list[Expr] = []
    for text in parts:
        if text is None:
            continue
        e = parse_condition(text)
        if e == Const(True):
            continue
        exprs.append(e)
    if not exprs:
        return ""
    return str(exprs[0] if len(exprs) == 1 else And(tuple(exprs)))


def _suffix(base: str, other: str) -> str:
    lead = re.match(r"\D*", base).group()  # type: ignore[union-attr]
    if lead and other.startswith(lead) and len(other) > len(lead):
        return other[len(lead) :]
    return "_" + other


def _fresh(wanted: str, taken: set[str]) -> str:
    name, k = wanted, 2
    while name in taken:
        name, k = f"{wanted}_{k}", k + 1
    taken.add(name)
    return name


def _fresh_place(taken: set[str]) -> str:
    numbers = [int(m.group(1)) for p in taken if (m := re.fullmatch(r"p(\d+)", p))]
    n = max(numbers, default=0) + 1
    while f"p{n}" in taken:
        n += 1
    taken.add(f"p{n}")
    return f"p{n}"


def _bfs_order(g: _Graph) -> dict[str, int]:
    """Distance of each transition from the initially marked places."""
    dist: dict[str, int] = {}
    queue = deque((p, 0) for p in g.net.place_ids if g.net.place(p).initial_tokens)
    seen = {p for p, _ in queue}
    while queue:
        p, d = queue.popleft()
        for t in g.outs[p]:
            if t not in dist:
                dist[t] = d
                for q in g.post[t]:
                    if q not in seen:
                        seen.add(q)
                        queue.append((q, d + 1))
    return dist


def _reduce_fork(
    net: PetriNet,
    conditions: dict[str, str],
    g: _Graph,
    fork: str,
    macros: dict[str, Macro],
    origin: dict[str, tuple[str, ...]],
) -> tuple[PetriNet, dict[str, str], list[DroppedCombination]]:
    parser = _Parser(g, fork, macros)
    parser._unit_weights(fork)
    starts = tuple(g.post_t(fork))
    valid: list[tuple[_Alt, str]] = []
    dropped: list[DroppedCombination] = []
    for _combo, m in parser.combine(fork, frozenset()):
        if m.escaped:
            dropped.append(DroppedCombination(fork, starts, m.choices, m.escaped))
            continue
        joins = parser.closing_joins(m.ends)
        if not joins:
            dropped.append(
                DroppedCombination(
                    fork,
                    starts,
                    m.choices,
                    f"branches end in {', '.join(sorted(m.ends))} with no single join",
                )
            )
        for tj in joins:
            valid.append((m, tj))
    if not valid:
        reasons = "; ".join(sorted({d.reason for d in dropped})) or "no branch alternative"
        raise NetError(
            f"transition {fork}",
            "its concurrent branches never meet at a single join transition, so they cannot "
            f"be reduced to a macro-place (paper III.B): {reasons}",
        )
    region = set(starts).union(*(m.places for m, _ in valid))
    removed = {fork} | {t for t in net.transition_ids if set(g.pre[t]) & region}
    for p in sorted(region):
        if net.place(p).initial_tokens:
            raise NetError(
                f"place {p}",
                f"holds initial tokens inside the concurrent branches of {fork}; cannot reduce",
            )
        for t in g.ins[p]:
            if t not in removed and t != fork:
                raise NetError(
                    f"place {p}",
                    f"inside the concurrent branches of {fork} but also fed by transition {t} "
                    "from outside them (a loop into a branch cannot be reduced)",
                )
    # Removed transitions free their ids (a plain fork keeps its name); place
    # numbers are never reused, so a macro-place gets the next p<n> of all places.
    taken = set(net.place_ids) | (set(net.transition_ids) - removed)
    places = [p for p in net.places if p.id not in region]
    transitions = [t for t in net.transitions if t.id not in removed]
    arcs = [
        a
        for a in net.arcs
        if a.source not in region
        and a.target not in region
        and a.source not in removed
        and a.target not in removed
    ]
    new_conditions = {t: c for t, c in conditions.items() if t not in removed}
    tasks = g.tasks
    for m, tj in valid:
        suffix = "".join(_suffix(fork, c) for c in m.choices)
        entry = _fresh(fork + suffix, taken)
        exit_ = _fresh(tj + "".join(_suffix(tj, c) for c in m.choices), taken)
        macro_id = _fresh_place(taken)
        cond = _condition([conditions.get(fork), *(conditions.get(c) for c in m.choices)])
        places.append(
            Place(
                id=macro_id, name=f"{fork}..{tj} [{cond or 'true'}]", role=PlaceRole.PRIMITIVE_TASK
            )
        )
        assert m.expr is not None
        macros[macro_id] = Macro(macro_id, cond, m.expr)
        transitions += [Transition(id=entry), Transition(id=exit_)]
        origin[entry] = (fork, *m.choices)
        origin[exit_] = (tj, *m.choices)
        if cond:
            new_conditions[entry] = cond
        if conditions.get(tj):
            new_conditions[exit_] = conditions[tj]
        # Resource effect of the inner transitions, folded onto entry and exit.
        effect: dict[str, int] = {}
        for t in m.transitions:
            for p, w in g.pre[t].items():
                if p not in tasks:
                    effect[p] = effect.get(p, 0) - w
            for p, w in g.post[t].items():
                if p not in tasks:
                    effect[p] = effect.get(p, 0) + w
        entry_in = {p: w for p, w in g.pre[fork].items()}
        entry_out = {p: w for p, w in g.post[fork].items() if p not in tasks}
        exit_in = {p: w for p, w in g.pre[tj].items() if p not in tasks}
        exit_out = dict(g.post[tj])
        for p, d in effect.items():
            if d < 0:
                entry_in[p] = entry_in.get(p, 0) - d
            elif d > 0:
                exit_out[p] = exit_out.get(p, 0) + d
        entry_out[macro_id] = 1
        exit_in[macro_id] = 1
        arcs += [Arc(source=p, target=entry, weight=w) for p, w in entry_in.items()]
        arcs += [
            Arc(source=p, target=entry, weight=w, kind=ArcKind.INHIBITOR)
            for p, w in g.inhib[fork].items()
        ]
        arcs += [Arc(source=entry, target=p, weight=w) for p, w in entry_out.items()]
        arcs += [Arc(source=p, target=exit_, weight=w) for p, w in exit_in.items()]
        arcs += [
            Arc(source=p, target=exit_, weight=w, kind=ArcKind.INHIBITOR)
            for p, w in g.inhib[tj].items()
            if p not in region
        ]
        arcs += [Arc(source=exit_, target=p, weight=w) for p, w in exit_out.items()]
    new_net = PetriNet(places=tuple(places), transitions=tuple(transitions), arcs=tuple(arcs))
    return new_net, new_conditions, dropped


def reduce_concurrency(doc: NetDocument) -> ReducedNet:
    """Replace every group of concurrent branches of ``doc`` by macro-places.

    Returns:
        The reduced net; when the net has no fork its structure is unchanged.

    Raises:
        NetError: a fork whose branches cannot be reduced (see the module notes).
    """
    net = doc.net
    conditions = dict(doc.interpretation.conditions)
    original_tasks = frozenset(p.id for p in net.places if p.role is PlaceRole.PRIMITIVE_TASK)
    macros: dict[str, Macro] = {}
    origin: dict[str, tuple[str, ...]] = {}
    dropped: list[DroppedCombination] = []
    while True:
        g = _Graph(net, original_tasks | frozenset(macros))
        forks = [t for t in net.transition_ids if len(g.post_t(t)) >= 2]
        if not forks:
            break
        dist = _bfs_order(g)
        order = {t: i for i, t in enumerate(net.transition_ids)}
        fork = min(forks, key=lambda t: (dist.get(t, len(order) + 1), order[t]))
        try:
            net, conditions, more = _reduce_fork(net, conditions, g, fork, macros, origin)
        except RecursionError:  # the branch walk recurses once per place
            raise NetError(
                f"transition {fork}", "its concurrent branches are too long to reduce"
            ) from None
        dropped += more
    remaining = frozenset(p for p in original_tasks if p in net.place_ids)
    return ReducedNet(net, conditions, remaining, macros, origin, tuple(dropped))

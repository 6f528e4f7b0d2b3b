"""Static check that conflicts are resolved by exclusive conditions.

Paper II.A: "Task execution cannot be non-deterministic. Hence, whenever
conflicts occur, each transition in the conflict set must be associated to a
logical condition defined over a subset of the event set, such that no more
than one logical condition from the conflict set will be true at a time."

Two transitions are in structural conflict when they share an input place
that is not a control place (tokens an operator puts in a control place go to
the first transition in firing order, by design). The pair is *exclusive*
when one of these holds:

* some shared primitive-task place routes disjoint statuses to them
  (e.g. the success and the error exit), or, for every common status, the
  conjunction of both conditions and the status event ``<place>.<status>``
  is unsatisfiable (exact check by Shannon expansion,
  :func:`backend.petri.conditions.satisfying_assignment`) and both consume
  from the same primitive-task places, so they see the same events;
* one of the two conditions is unsatisfiable (that transition never fires).

Anything else is reported; the executor refuses to start unless the user
accepts the declared priority order (GSPN priority, then declaration order).
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass

from backend.executor.tables import STATUSES, ExecTables
from backend.petri.conditions import And, Const, Event, Expr, Not, satisfying_assignment


@dataclass(frozen=True)
class Conflict:
    """Two transitions in a structural conflict whose conditions can both hold (witness)."""

    first: str
    second: str
    place: str
    witness: dict[str, bool]
    status: str | None = None

    def describe(self) -> str:
        true = sorted(e for e, v in self.witness.items() if v)
        when = f"events {', '.join(true)} occurred" if true else "no event occurred"
        if self.status is not None:
            when += f" and the action ends with {self.status}"
        return (
            f"conflict on place {self.place}: their conditions are not mutually exclusive "
            f"(both hold when {when})"
        )


def _cond(tables: ExecTables, j: int) -> Expr:
    c = tables.conditions[j]
    return Const(True) if c is None else c


def _status_literals(place: str, status: str) -> list[Expr]:
    return [Event(f"{place}.{s}") if s == status else Not(Event(f"{place}.{s}")) for s in STATUSES]


def _pair_conflict(tables: ExecTables, a: int, b: int, shared: list[int]) -> Conflict | None:
    ca, cb = _cond(tables, a), _cond(tables, b)
    if satisfying_assignment(ca) is None or satisfying_assignment(cb) is None:
        return None
    ins_a = {i: (w, allowed) for i, w, allowed in tables.task_inputs[a]}
    ins_b = {i: (w, allowed) for i, w, allowed in tables.task_inputs[b]}
    same_sources = {i: w for i, (w, _) in ins_a.items()} == {i: w for i, (w, _) in ins_b.items()}
    shared_tasks = [i for i in shared if i in ins_a]
    witness: dict[str, bool] | None = None
    status: str | None = None
    for i in shared_tasks:
        common = [s for s in STATUSES if s in ins_a[i][1] and s in ins_b[i][1]]
        if not common:
            return None
        if same_sources:
            place = tables.place_ids[i]
            sats = [
                satisfying_assignment(And((ca, cb, *_status_literals(place, s)))) for s in common
            ]
            found = [(w, s) for w, s in zip(sats, common, strict=True) if w is not None]
            if not found:
                return None
            if witness is None:
                synthetic = {f"{place}.{s}" for s in STATUSES}
                witness = {e: v for e, v in found[0][0].items() if e not in synthetic}
                status = found[0][1]
    if witness is None:
        witness = satisfying_assignment(And((ca, cb))) or satisfying_assignment(ca) or {}
    place = tables.place_ids[(shared_tasks or shared)[0]]
    return Conflict(tables.transition_ids[a], tables.transition_ids[b], place, witness, status)


def find_conflicts(tables: ExecTables, exempt: Collection[frozenset[str]] = ()) -> list[Conflict]:
    """Every pair of transitions in a non-exclusive structural conflict.

    Args:
        tables: the executor's tables of the net.
        exempt: pairs known never to be enabled together (from the
            reachability graph, computed by the caller), so never a choice.
    """
    exempt = set(exempt)
    found: list[Conflict] = []
    by_place: dict[int, list[int]] = {}
    for j, pre in enumerate(tables.pre):
        for i, _ in pre:
            if not tables.control[i]:
                by_place.setdefault(i, []).append(j)
    seen: set[tuple[int, int]] = set()
    control = {i for i, c in enumerate(tables.control) if c}
    for group in by_place.values():
        for x, a in enumerate(group):
            for b in group[x + 1 :]:
                key = (min(a, b), max(a, b))
                if key in seen:
                    continue
                seen.add(key)
                if frozenset((tables.transition_ids[a], tables.transition_ids[b])) in exempt:
                    continue
                shared = sorted(
                    ({i for i, _ in tables.pre[a]} & {i for i, _ in tables.pre[b]}) - control
                )
                conflict = _pair_conflict(tables, key[0], key[1], shared)
                if conflict is not None:
                    found.append(conflict)
    return found

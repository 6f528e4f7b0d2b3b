"""Conformance of logs against the net: token-based replay.

Each trace's firing sequence is replayed on the net from m0 (van der Aalst,
*Process Mining*, 2nd ed., 2016, sec. 8.2). Counters per trace: p tokens
produced (m0's tokens count as produced by the environment), c consumed,
m missing (created because a logged transition was not enabled), r
remaining (left after the final marking is consumed). A transition fires
whether or not it is enabled: missing tokens are added to its input places
first. At the end the environment consumes the final marking (its tokens
count in c; the ones absent count in m). Fitness (eq. 8.1):

    fitness = 1/2 (1 - m / c) + 1/2 (1 - r / p)

and over the log the same with each counter summed over the traces. A
trace the net can replay from m0 to the final marking has fitness 1.

Operator token changes (an insertion or removal recorded in the log) are
replayed as the environment's: an insertion produces tokens, a removal
consumes them (missing ones are created first). Inhibitor arcs and
capacities are not part of token replay (the textbook's P/T semantics):
only the input and output arcs move tokens.

The final marking is given, or found from the net: the one reachable
marking that satisfies the declared goal marking, else the one reachable
dead marking (:func:`final_marking_of`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np
from pydantic import BaseModel, ConfigDict

from backend.analysis.reachability import explore
from backend.petri.compiled import CompiledNet
from backend.petri.document import NetDocument
from backend.petri.errors import NetError

FINAL_MARKING_STATES = 200_000
"""Reachable markings searched for the final marking."""


@dataclass(frozen=True)
class Step:
    """One logged step: a firing of ``transition``, or an operator's token
    change of ``delta`` on ``place`` (``transition`` None)."""

    transition: str | None
    place: str | None = None
    delta: int = 0


class TraceFitness(BaseModel):
    """Replay of one trace.

    Attributes:
        name: the trace (a run id for rtm's own logs).
        fitness: eq. 8.1 on this trace's counters.
        produced, consumed, missing, remaining: p, c, m, r.
        failing_transitions: transition -> times it fired without being enabled.
        missing_by_place, remaining_by_place: where tokens were missing / left.
        unknown_activities: logged activities that are no transition of the
            net (skipped), with their counts.
        steps: the steps replayed.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str
    fitness: float
    produced: int
    consumed: int
    missing: int
    remaining: int
    failing_transitions: dict[str, int]
    missing_by_place: dict[str, int]
    remaining_by_place: dict[str, int]
    unknown_activities: dict[str, int]
    steps: int


@dataclass(frozen=True)
class Conformance:
    """Replay of a whole log.

    Attributes:
        fitness: eq. 8.1 on the counters summed over all traces.
        traces: per trace, in log order.
        final_marking: the marking the environment consumes at the end.
        failing_transitions, missing_by_place, remaining_by_place: summed
            over the traces (the heat map of the net).
    """

    fitness: float
    produced: int
    consumed: int
    missing: int
    remaining: int
    traces: list[TraceFitness]
    final_marking: dict[str, int]
    failing_transitions: dict[str, int] = field(default_factory=dict)
    missing_by_place: dict[str, int] = field(default_factory=dict)
    remaining_by_place: dict[str, int] = field(default_factory=dict)

    @property
    def failing_places(self) -> list[str]:
        """Places where replay found tokens missing or left over, worst first."""
        total = {
            p: self.missing_by_place.get(p, 0) + self.remaining_by_place.get(p, 0)
            for p in {*self.missing_by_place, *self.remaining_by_place}
        }
        return sorted(total, key=lambda p: (-total[p], p))


def fitness_of(produced: int, consumed: int, missing: int, remaining: int) -> float:
    """Eq. 8.1 of van der Aalst (2016); a term with a zero denominator is 1.

    >>> fitness_of(4, 4, 0, 0)
    1.0
    >>> fitness_of(6, 6, 1, 1)  # one token missing, one left: 1/2(5/6) + 1/2(5/6)
    0.8333333333333334
    """
    a = 1.0 - missing / consumed if consumed else 1.0
    b = 1.0 - remaining / produced if produced else 1.0
    return 0.5 * a + 0.5 * b


def _nonzero(ids: tuple[str, ...], v: np.ndarray) -> dict[str, int]:
    return {ids[i]: int(v[i]) for i in np.flatnonzero(v)}


def replay_trace(
    net: CompiledNet, name: str, steps: Iterable[Step], final: np.ndarray
) -> TraceFitness:
    """Token-based replay of one trace (see the module docstring)."""
    pre, post = net.pre.astype(np.int64), net.post.astype(np.int64)
    tindex, pindex = net.transition_index, net.place_index
    m = net.m0.astype(np.int64).copy()
    produced = int(m.sum())
    consumed = 0
    missing = np.zeros(net.n_places, dtype=np.int64)
    failing: dict[str, int] = {}
    unknown: dict[str, int] = {}
    n = 0
    for step in steps:
        n += 1
        if step.transition is None:
            if step.place is None or step.place not in pindex:
                key = f"place {step.place}"
                unknown[key] = unknown.get(key, 0) + 1
                continue
            i = pindex[step.place]
            if step.delta >= 0:
                m[i] += step.delta
                produced += step.delta
            else:
                lack = max(0, -step.delta - int(m[i]))
                missing[i] += lack
                m[i] += lack + step.delta
                consumed -= step.delta
            continue
        j = tindex.get(step.transition)
        if j is None:
            unknown[step.transition] = unknown.get(step.transition, 0) + 1
            continue
        need = pre[:, j]
        lack = np.maximum(need - m, 0)
        if lack.any():
            missing += lack
            m += lack
            failing[step.transition] = failing.get(step.transition, 0) + 1
        m -= need
        consumed += int(need.sum())
        m += post[:, j]
        produced += int(post[:, j].sum())
    lack = np.maximum(final - m, 0)
    missing += lack
    m += lack
    m -= final
    consumed += int(final.sum())
    total_missing, remaining = int(missing.sum()), int(m.sum())
    return TraceFitness(
        name=name,
        fitness=fitness_of(produced, consumed, total_missing, remaining),
        produced=produced,
        consumed=consumed,
        missing=total_missing,
        remaining=remaining,
        failing_transitions=failing,
        missing_by_place=_nonzero(net.place_ids, missing),
        remaining_by_place=_nonzero(net.place_ids, m),
        unknown_activities=unknown,
        steps=n,
    )


def _add(total: dict[str, int], part: Mapping[str, int]) -> None:
    for k, v in part.items():
        total[k] = total.get(k, 0) + v


def token_replay(
    net: CompiledNet,
    traces: Iterable[tuple[str, Iterable[Step]]],
    final_marking: Mapping[str, int],
) -> Conformance:
    """Replay every trace; fitness per trace and over the log (sums of counters).

    Raises:
        NetError: the final marking names an unknown place or a negative count.
    """
    final = np.zeros(net.n_places, dtype=np.int64)
    for p, k in final_marking.items():
        if p not in net.place_index:
            raise NetError(f"final_marking.{p}", "no such place in the net")
        if int(k) < 0:
            raise NetError(f"final_marking.{p}", f"token count must be >= 0, got {k}")
        final[net.place_index[p]] = int(k)
    results = [replay_trace(net, name, steps, final) for name, steps in traces]
    sums = [
        sum(getattr(t, k) for t in results)
        for k in ("produced", "consumed", "missing", "remaining")
    ]
    failing: dict[str, int] = {}
    missing: dict[str, int] = {}
    remaining: dict[str, int] = {}
    for t in results:
        _add(failing, t.failing_transitions)
        _add(missing, t.missing_by_place)
        _add(remaining, t.remaining_by_place)
    return Conformance(
        fitness=fitness_of(*sums),
        produced=sums[0],
        consumed=sums[1],
        missing=sums[2],
        remaining=sums[3],
        traces=results,
        final_marking={p: int(k) for p, k in final_marking.items() if int(k)},
        failing_transitions=failing,
        missing_by_place=missing,
        remaining_by_place=remaining,
    )


def final_marking_of(doc: NetDocument, max_states: int = FINAL_MARKING_STATES) -> dict[str, int]:
    """The net's final marking for replay: the one reachable marking that
    satisfies the declared goal marking, else the one reachable dead marking.

    Raises:
        NetError: none or several such markings, or the search hit its limit
            (the caller must then give the final marking).
    """
    net = CompiledNet.from_net(doc.net)
    ss = explore(net, max_states=max_states)
    goal = doc.interpretation.goal_marking
    # The non-zero counts of every state, not a dense states x places array.
    at, place, count = ss.marked_places(np.arange(ss.n_states))
    if goal:
        mask = np.ones(ss.n_states, dtype=bool)
        for p, k in goal.items():
            if p not in net.place_index:
                raise NetError(f"goal_marking.{p}", "no such place in the net")
            column = np.zeros(ss.n_states, dtype=np.int64)
            on = place == net.place_index[p]
            column[at[on]] = count[on]
            mask &= column == int(k)
        what = "reachable markings satisfy the goal marking"
    else:
        out_degree = np.bincount(ss.src, minlength=ss.n_states)
        mask = out_degree[: ss.n_states] == 0
        if ss.n_expanded is not None:
            mask[ss.n_expanded :] = False
        what = "reachable markings are dead"
    hits = np.flatnonzero(mask)
    if len(hits) == 1 and ss.complete:
        row = at == hits[0]
        return {net.place_ids[int(q)]: int(k) for q, k in zip(place[row], count[row], strict=True)}
    if not ss.complete:
        problem = f"the reachability search stopped at {ss.n_states} markings"
    else:
        problem = f"{len(hits)} {what}"
    raise NetError(
        "final_marking",
        f"{problem}, so the final marking of the replay is not unique; give it explicitly",
    )

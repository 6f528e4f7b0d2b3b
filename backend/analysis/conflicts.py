"""Structural conflicts and the exclusivity of their conditions (paper II.A).

A *structural conflict* is a place with two or more output transitions
(normal arcs; Murata 1989, sec. II calls such a place a choice). The paper
requires deterministic task execution: "whenever conflicts occur, each
transition in the conflict set must be associated to a logical condition
defined over a subset of the event set, such that no more than one logical
condition from the conflict set will be true at a time."

A conflict set is *exclusive* when no two of its conditions can hold
together, i.e. ``c_i and c_j`` is unsatisfiable for every pair. A transition
without a condition has the condition ``true``, so two unconditioned
transitions of one conflict set are never exclusive. When a set is not
exclusive, the witness names the first offending pair (in net order) and an
assignment of the events of both conditions that makes both true.

Given the net's coverability tree, only pairs that are enabled together at
some marking of the tree are checked (an *effective* conflict): a structural
conflict whose transitions are never enabled at the same time, like the join
place of two alternative branches, then counts as exclusive. The witness
also names a tree node where both transitions are enabled. A complete
reachability graph gives the same check exactly (``rtm analyze`` uses it for
bounded nets; the witness then names a reachable marking). An incomplete
tree or graph is not used (the check stays structural), since the enabled
sets of its unexpanded nodes are unknown.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from backend.analysis.reachability import StateSpace
from backend.petri.conditions import And, Expr, satisfying_assignment
from backend.petri.document import NetDocument

if TYPE_CHECKING:  # loaded by the nets that have a tree
    from backend.analysis.coverability import CoverabilityTree


@dataclass(frozen=True)
class ConflictSet:
    """The output transitions of one place and whether their conditions exclude each other.

    Attributes:
        place: the place in conflict.
        transitions: its output transitions (normal arcs), in net order.
        exclusive: True when at most one condition of the set can be true at a time.
        witness: None when exclusive, else
            ``{"transitions": [ti, tj], "events": {event: bool}}``, an
            assignment under which the conditions of ti and tj are both true.
    """

    place: str
    transitions: tuple[str, ...]
    exclusive: bool
    witness: dict[str, Any] | None

    def to_dict(self) -> dict[str, Any]:
        return {
            "place": self.place,
            "transitions": list(self.transitions),
            "exclusive": self.exclusive,
            "witness": self.witness,
        }


def _both_true(ci: Expr, cj: Expr) -> dict[str, bool] | None:
    """An event assignment making ci and cj true together, or None."""
    return satisfying_assignment(And((ci, cj)))


def _enabled_together(tree: CoverabilityTree) -> dict[frozenset[str], int]:
    """Pairs of transitions enabled at the same tree node -> first such node.

    An expanded node's children are exactly its enabled transitions.
    """
    from backend.analysis.coverability import NodeClass

    pairs: dict[frozenset[str], int] = {}
    for node in tree.nodes:
        if node.kind is not NodeClass.NEW:
            continue
        enabled = sorted({t for t, _ in tree.children[node.id]})
        for i, ti in enumerate(enabled):
            for tj in enabled[i + 1 :]:
                pairs.setdefault(frozenset((ti, tj)), node.id)
    return pairs


def _structural_pairs(doc: NetDocument) -> set[frozenset[str]]:
    """Every pair of distinct transitions sharing an input place."""
    return {
        frozenset((a, b))
        for place in doc.net.place_ids
        for a in doc.net.output_transitions(place)
        for b in doc.net.output_transitions(place)
        if a != b
    }


def _enabled_together_in(ss: StateSpace, pairs: set[frozenset[str]]) -> dict[frozenset[str], int]:
    """Of ``pairs``, those enabled at a common reachable marking -> first such state.

    A state enables exactly the transitions labelling its out-edges.
    """
    index = {t: j for j, t in enumerate(ss.net.transition_ids)}
    from backend.analysis import native

    if native.library() is not None and pairs:
        from backend.analysis.properties import sorted_edges

        listed = list(pairs)
        ends = [tuple(index[t] for t in sorted(pair)) for pair in listed]
        indptr, _, tr = sorted_edges(ss)
        first = native.enabled_together(ss.n_states, ss.net.n_transitions, indptr, tr, ends)
        return {pair: int(f) for pair, f in zip(listed, first.tolist(), strict=True) if f >= 0}
    enabled: dict[str, np.ndarray] = {}
    for t in {t for pair in pairs for t in pair}:
        mask = np.zeros(ss.n_states, dtype=bool)
        mask[ss.src[ss.transition == index[t]]] = True
        enabled[t] = mask
    out: dict[frozenset[str], int] = {}
    for pair in pairs:
        a, b = sorted(pair)
        both = np.flatnonzero(enabled[a] & enabled[b])
        if both.size:
            out[pair] = int(both[0])
    return out


def conflict_sets(
    doc: NetDocument,
    *,
    tree: CoverabilityTree | None = None,
    state_space: StateSpace | None = None,
) -> list[ConflictSet]:
    """Every structural conflict of the net, with the exclusivity of its conditions.

    Args:
        doc: the net document; conditions come from its interpretation
            (transitions without one have ``true``).
        tree: optional complete coverability tree of ``doc.net``; when given,
            only pairs enabled together at some node are checked, and the
            witness carries that node's id under ``"node"``.
        state_space: optional complete reachability graph of ``doc.net``
            (preferred over the tree): the same effective check, exact; the
            witness carries a reachable marking enabling both under
            ``"marking"``.

    Returns:
        One :class:`ConflictSet` per place with two or more output
        transitions, in net order of the places.

    >>> from backend.petri.document import document_from_dict
    >>> doc = document_from_dict({
    ...     "net": {"places": [{"id": "p", "initial_tokens": 1}],
    ...             "transitions": [{"id": "a"}, {"id": "b"}],
    ...             "arcs": [{"source": "p", "target": "a"}, {"source": "p", "target": "b"}]},
    ...     "interpretation": {"events": ["e"], "conditions": {"a": "e", "b": "not e"}}})
    >>> [(c.place, c.transitions, c.exclusive) for c in conflict_sets(doc)]
    [('p', ('a', 'b'), True)]
    """
    conditions = doc.conditions()
    order = {t: i for i, t in enumerate(doc.net.transition_ids)}
    together: dict[frozenset[str], int] | None = None
    if state_space is not None and state_space.complete:
        together = _enabled_together_in(state_space, _structural_pairs(doc))
    elif tree is not None and tree.complete:
        together = _enabled_together(tree)
    result: list[ConflictSet] = []
    # (witness, state) of the witnesses that name a reachable marking: decoded
    # together at the end, one call for all rather than one per conflict set
    at_state: list[tuple[dict[str, Any], int]] = []
    for place in doc.net.place_ids:
        outputs = sorted(set(doc.net.output_transitions(place)), key=order.__getitem__)
        if len(outputs) < 2:
            continue
        witness = None
        for i, ti in enumerate(outputs):
            for tj in outputs[i + 1 :]:
                node = None
                if together is not None:
                    node = together.get(frozenset((ti, tj)))
                    if node is None:
                        continue  # never enabled at the same time
                events = _both_true(conditions[ti], conditions[tj])
                if events is not None:
                    witness = {"transitions": [ti, tj], "events": events}
                    if node is not None and state_space is not None and state_space.complete:
                        at_state.append((witness, node))
                    elif node is not None:
                        witness["node"] = node
                    break
            if witness is not None:
                break
        result.append(ConflictSet(place, tuple(outputs), witness is None, witness))
    if at_state:
        assert state_space is not None
        rows = state_space.marking_rows(np.array([node for _, node in at_state]))
        for (witness, _), row in zip(at_state, rows, strict=True):
            witness["marking"] = dict(state_space.net.marking_from_vector(row).items())
    return result


def never_enabled_together(
    doc: NetDocument, max_states: int = 100_000
) -> frozenset[frozenset[str]]:
    """Pairs of transitions sharing an input place that no reachable marking
    enables together (a structural conflict that never is an effective one,
    e.g. the join place of two alternative branches, paper Fig. 1 a).

    Read from the complete reachability graph from m0; empty when the graph
    has more than ``max_states`` markings (nothing is then proven). The
    executor exempts these pairs from its exclusivity check; an operator's
    tokens may still lead beyond the markings reachable from m0.
    """
    from backend.analysis.reachability import explore
    from backend.petri.compiled import CompiledNet

    candidates = _structural_pairs(doc)
    if not candidates:
        return frozenset()
    ss = explore(CompiledNet.from_net(doc.net), max_states=max_states)
    if not ss.complete:
        return frozenset()
    return frozenset(candidates - set(_enabled_together_in(ss, candidates)))

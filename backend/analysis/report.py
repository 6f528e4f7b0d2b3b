"""The qualitative report of a net (paper II.D and III.B): boundedness,
safeness, deadlocks, liveness, reversibility (properness), invariants,
conflicts, the coverability tree; the figures ``rtm analyze --json`` prints.

How boundedness is decided, cheapest first:

1. a net whose places are all covered by positive P-semiflows is
   structurally bounded (Murata 1989, sec. V, Theorem 20), whatever m0;
2. otherwise the Karp-Miller coverability tree is built (up to the state
   limit); it has an omega exactly when the net is unbounded;
3. when the tree does not finish within the limit, the reachability graph
   is explored; if it completes, the net is bounded.

For bounded nets every behavioural property comes from the reachability
graph (strongly connected components for liveness and home markings). The
coverability tree of a bounded net expands every distinct marking once and
adds one child per enabled transition, so it has 1 + |E| nodes, |E| the edge
count of the reachability graph; when the tree was not built, that identity
gives ``coverability_nodes`` (tested against the built tree on small nets).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from backend.analysis import cover_native
from backend.analysis.catalogue import MAX_STATES
from backend.analysis.conflicts import conflict_sets
from backend.analysis.invariants import has_positive_p_invariant, p_semiflows, t_semiflows
from backend.analysis.parallel import Aside, threads_allowed
from backend.analysis.properties import (
    dead_states,
    liveness_levels,
    place_bounds,
    reversibility,
    shortest_path,
)
from backend.analysis.reachability import StateSpace, explore
from backend.petri.compiled import CompiledNet
from backend.petri.document import NetDocument
from backend.petri.errors import NotEnabled
from backend.petri.marking import OMEGA, Marking
from backend.petri.semantics import enabled_transitions, fire

if TYPE_CHECKING:  # the tree and the flow bases load with the nets that need them
    from backend.analysis.coverability import CoverabilityTree
    from backend.analysis.early_search import EarlySearch

ProgressFn = Callable[[str, int], None]

DEFAULT_MAX_STATES = MAX_STATES  # one limit for every analysis (catalogue)
# Karp-Miller runs in Python on omega vectors; past this many nodes the
# vectorised reachability search is the faster way to learn boundedness.
TREE_BUDGET = 200_000
SEMIFLOW_MAX_ROWS = 20_000
# Largest places x transitions for which minimal semiflows are enumerated by
# the Farkas table (its rows are as long as the net: a ring of 512 takes ~1 s);
# bigger nets get a flow basis by sparse elimination instead.
FARKAS_LIMIT = 1 << 18
# Reachability graphs from this many edges get their strongly connected
# components in a thread of their own, beside the conflict check (about a
# millisecond of work each at this size: more than a thread's start-up).
PARALLEL_EDGES = 1 << 16


class _CalledOff(Exception):
    """The search started aside of the invariants is not needed after all."""


@dataclass
class QualitativeReport:
    figures: dict[str, Any]
    partial: bool
    notes: list[str] = field(default_factory=list)
    tree: CoverabilityTree | None = None
    state_space: StateSpace | None = None


@dataclass(frozen=True)
class _Invariants:
    """What the report knows of the net's flows (see :func:`_semiflows`)."""

    method: str  # "farkas", "flow_basis" or "none"
    p_flows: Sequence[dict[str, int]]
    t_flows: Sequence[dict[str, int]]
    p_signed: list[dict[str, int]] | None
    t_signed: list[dict[str, int]] | None
    structurally_bounded: bool


def _semiflows(cn: CompiledNet, notes: list[str]) -> _Invariants:
    """Minimal semiflows by the Farkas table on small nets; beyond ``FARKAS_LIMIT``
    an integer basis of the flow space by sparse elimination (as TINA's flow
    bases), whose positive vectors are semiflows; beyond that, nothing but the
    linear program for structural boundedness."""
    if cn.n_places * cn.n_transitions <= FARKAS_LIMIT:
        p = p_semiflows(cn, max_rows=SEMIFLOW_MAX_ROWS)
        t = t_semiflows(cn, max_rows=SEMIFLOW_MAX_ROWS)
        for label, res in (("P", p), ("T", t)):
            if not res.complete:
                notes.append(
                    f"{label}-semiflow enumeration stopped at {SEMIFLOW_MAX_ROWS} intermediate "
                    f"rows; the {label}-semiflows listed are a subset"
                )
        covered = cn.n_places > 0 and _covers_all_places(p.semiflows, cn)
        return _Invariants("farkas", p.semiflows, t.semiflows, None, None, covered)
    from backend.analysis.flow_basis import p_flow_basis, t_flow_basis

    size = f"{cn.n_places} places x {cn.n_transitions} transitions"
    pb, tb = p_flow_basis(cn), t_flow_basis(cn)
    if pb is None or tb is None:
        notes.append(
            f"P- and T-semiflows not enumerated: {size} is too large for the Farkas table and "
            "the flow-basis elimination outgrew its budget; structural boundedness was decided "
            "by linear programming (y >= 1, y^T C = 0)"
        )
        return _Invariants("none", [], [], None, None, has_positive_p_invariant(cn))
    notes.append(
        f"{size} is beyond the Farkas table's limit: the P- and T-semiflows listed are the "
        "positive vectors of an integer basis of the flows (sparse exact elimination), not "
        "every minimal semiflow; p_flows_signed / t_flows_signed hold the rest of each basis"
    )
    p_flows = _named(cn.place_ids, pb.semiflows)
    covered = cn.n_places > 0 and _covers_all_places(p_flows, cn)
    if not covered:
        covered = has_positive_p_invariant(cn)
    return _Invariants(
        "flow_basis",
        p_flows,
        _named(cn.transition_ids, tb.semiflows),
        _named(cn.place_ids, [v for v in pb.vectors if min(v.values()) < 0]),
        _named(cn.transition_ids, [v for v in tb.vectors if min(v.values()) < 0]),
        covered,
    )


def _named(ids: tuple[str, ...], vectors: Sequence[dict[int, int]]) -> list[dict[str, int]]:
    return [{ids[i]: c for i, c in v.items()} for v in vectors]


def _covers_all_places(flows: Sequence[dict[str, int]], cn: CompiledNet) -> bool:
    support: set[str] = set()
    for f in flows:
        support.update(f)
    return support >= set(cn.place_ids)


def _replayable_trace(doc: NetDocument, path: list[str]) -> bool:
    """True when ``path`` fires from m0 with the exact firing rule and ends dead."""
    m = Marking(doc.net.initial_marking())
    try:
        for t in path:
            m = fire(doc.net, m, t)
    except NotEnabled:
        return False
    return not enabled_transitions(doc.net, m)


def _tree_path(tree: CoverabilityTree, node_id: int) -> list[str]:
    path: list[str] = []
    node = tree.nodes[node_id]
    while node.parent is not None:
        assert node.via is not None
        path.append(node.via)
        node = tree.nodes[node.parent]
    return path[::-1]


def _behaviour(ss: StateSpace) -> tuple[tuple[bool, int, list[str] | None], dict[str, str]]:
    """Reversibility and liveness levels: the part of the report that needs
    the strongly connected components (C kernels, the GIL released)."""
    return reversibility(ss), liveness_levels(ss)


def _bounded_figures(
    ss: StateSpace,
    behaviour: tuple[tuple[bool, int, list[str] | None], dict[str, str]],
) -> dict[str, Any]:
    cn = ss.net
    bounds = place_bounds(ss)
    dead = dead_states(ss)
    trace = shortest_path(ss, dead) if len(dead) else None
    (reversible, homes, _counter), levels = behaviour
    return {
        "bounded": True,
        "safe": all(b <= 1 for b in bounds.values()),
        "place_bounds": {p: int(bounds[p]) for p in cn.place_ids},
        "max_tokens_in_marking": int(ss.max_total),
        "reachable_markings": int(ss.n_states),
        "reachability_edges": int(ss.n_edges),
        "deadlock_markings": len(dead),
        "deadlock_trace": trace,
        "transition_liveness": {t: levels[t] for t in cn.transition_ids},
        "live": all(v == "live" for v in levels.values()),
        "reversible": bool(reversible),
        "home_markings": int(homes),
        "reversibility_counterexample": _counter,
        "omega_places": [],
    }


def _unbounded_figures(doc: NetDocument, tree: CoverabilityTree) -> dict[str, Any]:
    from backend.analysis.coverability import NodeClass

    cn_places = doc.net.place_ids
    bounds: dict[str, int | str] = dict.fromkeys(cn_places, 0)
    used: set[str] = set()
    for node in tree.nodes:
        if node.via is not None:
            used.add(node.via)
        for p, n in node.marking.items():
            if n is OMEGA:
                bounds[p] = "omega"
            elif bounds[p] != "omega" and n > bounds[p]:
                bounds[p] = n
    trace = None
    for node in tree.nodes:
        if node.kind is NodeClass.TERMINAL and all(n is not OMEGA for n in node.marking.values()):
            path = _tree_path(tree, node.id)
            if _replayable_trace(doc, path):
                trace = path
                break
    levels: dict[str, str | None] = {
        t: ("dead" if t not in used else None) for t in doc.net.transition_ids
    }
    return {
        "bounded": False,
        "safe": False,
        "place_bounds": bounds,
        "max_tokens_in_marking": "omega",
        "reachable_markings": None,
        "deadlock_markings": None,
        "deadlock_trace": trace,
        "transition_liveness": levels,
        "transition_liveness_lower_bound": {
            t: ("dead" if t not in used else "L1") for t in doc.net.transition_ids
        },
        "live": False if any(v == "dead" for v in levels.values()) else None,
        "reversible": None,
        "home_markings": None,
        "omega_places": list(tree.omega_places),
    }


def qualitative_report(
    doc: NetDocument,
    max_states: int = DEFAULT_MAX_STATES,
    progress: ProgressFn | None = None,
    started: EarlySearch | None = None,
) -> QualitativeReport:
    """Compute every figure of ``rtm analyze``; never runs past ``max_states``.

    ``started``: the search of the net's file begun before the document was
    loaded (:mod:`backend.analysis.early_search`); its result stands in for
    the report's own search when it ran on this very net and limit.
    """
    cn = CompiledNet.from_net(doc.net)
    notes: list[str] = []
    say = progress or (lambda stage, n: None)

    def search(called_off: threading.Event | None = None) -> StateSpace:
        say("reachability", 0)
        if started is not None:
            started.progress = lambda n, level: say("reachability", n)
            ss = started.result_for(cn, max_states)
            if ss is not None:
                return ss

        def progress(n: int, level: int) -> None:
            if called_off is not None and called_off.is_set():
                raise _CalledOff
            say("reachability", n)

        return explore(cn, max_states=max_states, progress=progress)

    # A net too large for dense vectors has slow invariants (sparse flow
    # bases) and a large search; the search is needed unless a coverability
    # tree is built and shows the net unbounded, and no tree is built for a
    # structurally bounded net. So the search starts first, aside, while the
    # invariants are computed; when they do not show structural boundedness
    # and a tree is to be built, the search is called off (it stops when it
    # next hands back to grow its buffers) and the report goes on as without it.
    early: Aside[StateSpace] | None = None
    called_off = threading.Event()
    if started is None and not cn.small_enough_for_dense and threads_allowed():
        early = Aside(lambda: search(called_off), worth_a_thread=True)
    say("invariants", 0)
    inv = _semiflows(cn, notes)
    structurally_bounded = inv.structurally_bounded
    build_tree = not structurally_bounded and (
        cn.small_enough_for_dense or cover_native.library() is not None
    )
    if early is not None and build_tree:
        called_off.set()
        early = None

    tree: CoverabilityTree | None = None
    bounded: bool | None = True if structurally_bounded else None
    if structurally_bounded:
        notes.append("every place is covered by a P-semiflow: the net is structurally bounded")
    elif build_tree:
        # the Python Karp-Miller construction needs dense vectors, the C one does not
        from backend.analysis.coverability import coverability_tree

        say("coverability", 0)
        tree = coverability_tree(cn, max_nodes=min(max_states, TREE_BUDGET))
        if tree.complete:
            bounded = tree.bounded
    if bounded is False and started is not None:
        started.call_off()  # an unbounded net: no search is needed
    if tree is not None and tree.approximate:
        notes.extend(tree.notes)

    ss: StateSpace | None = None
    partial = False
    if bounded is not False:
        ss = early.result() if early is not None else search()
        if not ss.complete:
            partial = True
            notes.append(
                f"state limit reached: {ss.n_states} markings explored (--max-states {max_states}); "
                "figures below are partial"
            )
        else:
            bounded = True

    effective_tree = tree if tree is not None and not tree.approximate else None
    if bounded is True and ss is not None and ss.complete:
        # The components (C) aside while this thread finds the conflicts.
        behaviour = Aside(lambda: _behaviour(ss), worth_a_thread=ss.n_edges >= PARALLEL_EDGES)
        conflicts = conflict_sets(doc, tree=effective_tree, state_space=ss)
        figures = _bounded_figures(ss, behaviour.result())
        figures["coverability_nodes"] = len(tree.nodes) if tree is not None else 1 + ss.n_edges
    else:
        conflicts = conflict_sets(doc, tree=effective_tree, state_space=ss)
        if bounded is False and tree is not None:
            figures = _unbounded_figures(doc, tree)
            figures["coverability_nodes"] = len(tree.nodes)
        else:
            figures = _partial_figures(ss, tree)

    figures = {
        "places": cn.n_places,
        "transitions": cn.n_transitions,
        **figures,
        "p_semiflows": inv.p_flows,
        "t_semiflows": inv.t_flows,
        "semiflow_method": inv.method,
        "p_flows_signed": inv.p_signed,
        "t_flows_signed": inv.t_signed,
        # Effective conflicts (pairs enabled together at a reachable marking),
        # not merely structural: the join of two alternative branches (Fig. 1
        # a)'s p4) is no choice.
        "conflicts": [c.to_dict() for c in conflicts],
        "partial": partial,
        "approximate": bool(tree.approximate) if tree is not None else cn.has_inhibitors,
        "notes": notes,
    }
    return QualitativeReport(
        figures=figures, partial=partial, notes=notes, tree=tree, state_space=ss
    )


def _partial_figures(ss: StateSpace | None, tree: CoverabilityTree | None) -> dict[str, Any]:
    """Figures known when the state limit stopped every search."""
    out: dict[str, Any] = {
        "bounded": None,
        "safe": None,
        "place_bounds": None,
        "max_tokens_in_marking": None,
        "reachable_markings": None,
        "deadlock_markings": None,
        "deadlock_trace": None,
        "transition_liveness": None,
        "live": None,
        "reversible": None,
        "home_markings": None,
        "omega_places": [],
        "coverability_nodes": len(tree.nodes) if tree is not None else 0,
    }
    if ss is not None:
        out["explored_markings"] = int(ss.n_states)
        dead = dead_states(ss)
        out["deadlock_markings_found"] = len(dead)
        out["deadlock_trace"] = shortest_path(ss, dead) if len(dead) else None
        out["place_bounds_lower"] = {p: int(v) for p, v in place_bounds(ss).items()}
    return out

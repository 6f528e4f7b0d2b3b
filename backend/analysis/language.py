"""The task language of a net (paper II.A and III.B).

Primitive tasks Pi are the terminal symbols of a grammar G, extended with
``||``, ``(`` and ``)`` for concurrency. Each string of the language is read
along a path of the coverability tree of the *reduced* net (concurrent
branches replaced by macro-places, :mod:`backend.analysis.reduction`), from
the root to a terminal node, one symbol per node visited; a macro-place
stands for its bracketed string, e.g. pi9 -> (pi2 pi4) || (pi3 (pi5 || pi6)).

Strings are structured (:class:`Symbol`, :class:`Seq`, :class:`Par`,
:class:`Macro`) so that cost and reliability can be propagated by eqs. (6)
and (7), bracketed sub-strings first, and printed by :func:`text`.

Rules for a tree node (paper III.B):

* exactly one primitive-task or macro place marked: that place's symbol;
* no primitive-task place marked but some resource place: a resource
  symbol, which prints as nothing but counts in eq. (7) with cost 0 and
  reliability 1 (the paper's rule for "states with only one place
  associated to a resource other than a primitive task");
* several primitive-task places marked at once: the net is outside the
  class of the paper (concurrency left unreduced), a :class:`NetError`;
* duplicate nodes are followed to the node they duplicate ("the path may
  include several visits to any duplicate node"). When that marking is
  already on the path the duplicate closes a cycle, which one path may walk
  at most ``cycle_bound`` times (a marking occurs at most cycle_bound + 1
  times); when the bound cuts a cycle the string ends there and is marked
  ``truncated``. A duplicate of a node of another branch is no cycle and is
  followed freely; one of a terminal node ends the string normally.
"""

from __future__ import annotations

from dataclasses import dataclass

from backend.analysis.coverability import NodeClass, coverability_tree
from backend.analysis.reduction import ReducedNet
from backend.analysis.task_expr import Macro, Node, Par, Seq, Symbol, SymbolKind, seq, text, to_data
from backend.petri.compiled import CompiledNet
from backend.petri.errors import NetError
from backend.petri.marking import OMEGA

__all__ = [
    "Language",
    "Macro",
    "Node",
    "Par",
    "Seq",
    "Symbol",
    "SymbolKind",
    "TaskString",
    "generate_language",
    "seq",
    "text",
    "to_data",
]


@dataclass(frozen=True)
class TaskString:
    """One string of the language.

    Attributes:
        expr: the string as a sequence of tree-node symbols.
        transitions: the transitions fired along the path (of the reduced net).
        truncated: the cycle bound cut the path before a terminal node.
    """

    expr: Seq
    transitions: tuple[str, ...]
    truncated: bool

    @property
    def text(self) -> str:
        return text(self.expr)

    @property
    def compact(self) -> str:
        return text(self.expr, expand=False)


@dataclass(frozen=True)
class Language:
    strings: tuple[TaskString, ...]
    cycle_bound: int
    limit_reached: bool
    tree_nodes: int


def _node_symbol(reduced: ReducedNet, marking: dict[str, object]) -> Node | None:
    marked = [p for p, n in marking.items() if n is OMEGA or n]
    tasks = [p for p in marked if p in reduced.task_places or p in reduced.macros]
    if len(tasks) > 1:
        raise NetError(
            "marking " + ", ".join(f"{p}:{marking[p]}" for p in sorted(marked)),
            f"primitive-task places {', '.join(sorted(tasks))} are marked together; concurrent "
            "branches must be reducible to macro-places (paper III.B)",
        )
    if tasks:
        p = tasks[0]
        return reduced.macros[p] if p in reduced.macros else Symbol(p)
    if marked:
        return Symbol(",".join(sorted(marked)), "resource")
    return None


def generate_language(
    reduced: ReducedNet,
    cycle_bound: int = 2,
    max_strings: int = 10_000,
    max_nodes: int = 200_000,
) -> Language:
    """The strings of the reduced net, read from its coverability tree.

    Args:
        reduced: the net after :func:`~backend.analysis.reduction.reduce_concurrency`.
        cycle_bound: how many times one path may re-enter the same original
            node through its duplicates (>= 0).
        max_strings: stop after this many distinct strings (``limit_reached``).
        max_nodes: bound of the coverability tree.

    Raises:
        NetError: bad bound, a tree that could not be completed, or
            concurrency left unreduced.
    """
    if isinstance(cycle_bound, bool) or not isinstance(cycle_bound, int) or cycle_bound < 0:
        raise NetError("cycle bound", f"must be a non-negative integer, got {cycle_bound!r}")
    if max_strings < 1:
        raise NetError("max strings", f"must be at least 1, got {max_strings!r}")
    tree = coverability_tree(CompiledNet.from_net(reduced.net), max_nodes=max_nodes)
    if not tree.complete:
        raise NetError(
            "coverability tree", f"not complete within {max_nodes} nodes; cannot list the strings"
        )
    symbols = [_node_symbol(reduced, n.marking.as_dict()) for n in tree.nodes]
    found: dict[tuple[Seq, bool], TaskString] = {}
    limit = False
    # Depth-first, children in firing order. Each stack entry carries its own
    # path: items, transitions, and how often each marking (by the id of the
    # node that first holds it) occurs on the path, as immutable tuples.
    Entry = tuple[int, tuple[Node, ...], tuple[str, ...], tuple[tuple[int, int], ...]]
    stack: list[Entry] = [(0, (), (), ())]
    while stack:
        node_id, items, fired, on_path = stack.pop()
        node = tree.nodes[node_id]
        sym = symbols[node_id]
        if sym is not None:
            items = (*items, sym)
        canonical = node.duplicate_of if node.duplicate_of is not None else node_id
        counts = dict(on_path)
        seen = counts.get(canonical, 0)
        counts[canonical] = seen + 1
        on_path = tuple(sorted(counts.items()))
        ended: bool | None = None  # None: go on; else the string ends (truncated or not)
        if tree.nodes[canonical].kind is NodeClass.TERMINAL:
            ended = False
        elif node.kind is NodeClass.DUPLICATE and seen > cycle_bound:
            # The marking is already on this path: a cycle, walked at most
            # cycle_bound times. (A duplicate of a node of another branch is
            # no cycle and is followed freely.)
            ended = True
        elif not tree.children[canonical]:
            ended = True  # a "new" node left unexpanded; cannot happen on a complete tree
        if ended is not None:
            key = (Seq(items), ended)
            if key not in found:
                found[key] = TaskString(Seq(items), fired, ended)
                if len(found) >= max_strings:
                    limit = True
                    break
            continue
        for t, child in reversed(tree.children[canonical]):
            stack.append((child, items, (*fired, t), on_path))
    return Language(tuple(found.values()), cycle_bound, limit, len(tree.nodes))

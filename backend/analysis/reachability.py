"""The reachability graph of a P/T net, built by a compiled breadth-first search.

The reachability graph has one node per marking reachable from m0 and one
edge m --t--> m' per enabled transition t with m' = m + C[:, t] (Murata 1989,
sec. IV-A and eq. (6)). The search itself is :mod:`backend.analysis.explore_compiled`
(C, or numba without the library): markings packed by their observed bounds into 64-bit words, a hash
set of packed markings, successors from the sparse kernel of
:class:`~backend.petri.compiled.CompiledNet`, edges in flat arrays.

States are numbered in discovery order (a FIFO queue), so state indices grow
with BFS depth and ``parent_edge`` gives a shortest-path tree from m0. Edges
are stored sorted by source state: ``dst`` with the cumulative out-degrees
is the graph's CSR form. Markings stay packed; the
dense (n_states, n_places) array is decoded only when asked for, and the
place bounds and the largest token total come from the search itself.

>>> from backend.petri.net import PetriNet, Place, Transition, Arc
>>> net = PetriNet(places=[Place(id="a", initial_tokens=1), Place(id="b")],
...                transitions=[Transition(id="go"), Transition(id="back")],
...                arcs=[Arc(source="a", target="go"), Arc(source="go", target="b"),
...                      Arc(source="b", target="back"), Arc(source="back", target="a")])
>>> ss = explore(CompiledNet.from_net(net))
>>> ss.n_states, ss.n_edges, ss.complete
(2, 2, True)
>>> ss.marking(1)
Marking({b: 1})
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cached_property
from typing import TYPE_CHECKING, Literal

import numpy as np

from backend.analysis.statespace_limit import MAX_STATES, StateLimitReached
from backend.petri.compiled import CompiledNet
from backend.petri.marking import Marking

if TYPE_CHECKING:  # the compiled search loads when a state space is too big for Python
    from backend.analysis.explore_compiled import CompiledSearch

__all__ = ["StateLimitReached", "StateSpace", "explore", "find_state"]

_DTYPES = (np.uint8, np.uint16, np.uint32, np.uint64)
# Edge room the compiled search starts with (the C search then grows it in
# place; the numba one hands back to Python to have it grown).
_BATCH_EDGES = 1 << 14
# Transition tests (states x transitions) the plain-Python search may spend
# before the compiled search takes over: without the C library, below it
# starting numba costs more; with it, only tiny spaces stay in Python.
_SMALL_WORK = 50_000
_SMALL_WORK_C = 2_000


class StateSpace:
    """A (possibly partial) reachability graph.

    Attributes:
        net: the compiled net it belongs to.
        markings: (n_states, n_places) token counts in the smallest unsigned
            dtype that holds them; row 0 is m0. Decoded from the packed form
            on first use when the search kept it packed.
        src, dst: (n_edges,) int32 state indices of each edge. Edges are
            sorted by src, so ``dst`` with the running
            out-degree sum is the graph in CSR form.
        transition: (n_edges,) transition index of each edge.
        complete: False when ``max_states`` stopped the search.
        parent_edge: (n_states,) int64 index of the edge through which each
            state was first reached (-1 for m0); these edges form a BFS tree.
        n_expanded: states ``0 .. n_expanded-1`` have all their successors
            recorded (equals n_states when complete).
        indptr: (n_states + 1,) int64 CSR row pointers (edges of state v are
            ``indptr[v]:indptr[v+1]``) when the search recorded them, else None.
    """

    def __init__(
        self,
        net: CompiledNet,
        markings: np.ndarray | None = None,
        src: np.ndarray | None = None,
        dst: np.ndarray | None = None,
        transition: np.ndarray | None = None,
        complete: bool = True,
        parent_edge: np.ndarray | None = None,
        n_expanded: int | None = None,
        *,
        packed: _Packed | None = None,
        indptr: np.ndarray | None = None,
    ) -> None:
        if (markings is None) == (packed is None):
            raise ValueError("give either markings or packed")
        self.net = net
        if src is not None or indptr is None:
            self.__dict__["src"] = np.zeros(0, np.int32) if src is None else src
        self.dst = np.zeros(0, np.int32) if dst is None else dst
        self.transition = np.zeros(0, np.int16) if transition is None else transition
        self.complete = complete
        self.parent_edge = parent_edge
        self.n_expanded = n_expanded
        self._packed = packed
        self.indptr = indptr
        if markings is not None:
            self.__dict__["markings"] = markings

    @cached_property
    def markings(self) -> np.ndarray:
        assert self._packed is not None
        top = int(self._packed.bounds.max()) if self._packed.bounds.size else 0
        return self.markings_as(next(d for d in _DTYPES if top <= np.iinfo(d).max))

    def markings_as(self, dtype: type[np.integer]) -> np.ndarray:
        """The (n_states, n_places) markings in ``dtype`` (it must hold every
        count): decoded from the packed keys straight into it when they are
        packed, in blocks of about 4 M counts."""
        if "markings" in self.__dict__ or self._packed is None:
            return np.asarray(self.markings, dtype=dtype)
        out = np.empty((self._packed.n_states, self.net.n_places), dtype=dtype)
        block = max(1, (1 << 22) // max(1, self.net.n_places))
        for a in range(0, out.shape[0], block):
            self._packed.search.decode_range(a, out[a : a + block])
        return out

    @cached_property
    def src(self) -> np.ndarray:
        """(n_edges,) int32 source state of each edge, expanded from
        ``indptr`` on first use when the search kept row pointers only."""
        assert self.indptr is not None
        counts = np.diff(self.indptr).astype(np.int64)
        return np.repeat(np.arange(self.n_states, dtype=np.int32), counts)

    @property
    def n_states(self) -> int:
        if self._packed is not None:
            return self._packed.n_states
        return int(self.markings.shape[0])

    @property
    def n_edges(self) -> int:
        return int(self.dst.shape[0])

    @property
    def expanded(self) -> int:
        return self.n_states if self.n_expanded is None else self.n_expanded

    def marking_rows(self, rows: np.ndarray) -> np.ndarray:
        """Token counts (len(rows), n_places) of the given states."""
        if "markings" in self.__dict__ or self._packed is None:
            return np.asarray(self.markings[rows], dtype=np.int64)
        return self._packed.decode(np.asarray(rows))

    def marked_places(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The non-zero token counts of the given states as ``(position in
        rows, place, count)`` int64 arrays, sorted by position then place;
        from packed markings without a dense row per state."""
        rows = np.asarray(rows, dtype=np.int64)
        if "markings" in self.__dict__ or self._packed is None:
            dense = np.asarray(self.markings[rows], dtype=np.int64)
            at, place = np.nonzero(dense)
            return at.astype(np.int64), place.astype(np.int64), dense[at, place]
        return self._packed.search.marked(rows)

    def marking(self, i: int) -> Marking:
        """The name-keyed marking of state ``i``."""
        _, place, count = self.marked_places(np.array([i]))
        ids = self.net.place_ids
        return Marking({ids[p]: c for p, c in zip(place.tolist(), count.tolist(), strict=True)})

    @cached_property
    def place_maxima(self) -> np.ndarray:
        """(n_places,) largest count of each place over the states."""
        if self._packed is not None:
            return self._packed.bounds
        if not self.n_states:
            return np.zeros(self.net.n_places, dtype=np.int64)
        return np.asarray(self.markings.max(axis=0), dtype=np.int64)

    @cached_property
    def max_total(self) -> int:
        """The largest number of tokens in one state."""
        if self._packed is not None:
            return self._packed.max_total
        return int(self.markings.sum(axis=1, dtype=np.int64).max()) if self.n_states else 0


class _Packed:
    """Packed markings kept by the compiled search, decoded on demand."""

    def __init__(self, search, n_states: int) -> None:
        self.search = search
        self.n_states = n_states
        self.bounds = search.bounds
        self.max_total = int(search.counters[3])

    def decode(self, rows: np.ndarray) -> np.ndarray:
        return self.search.decode(rows)


def find_state(ss: StateSpace, marking: Marking | np.ndarray) -> int | None:
    """Index of ``marking`` in ``ss``, or None when it is not among its states."""
    if isinstance(marking, Marking):
        if any(p not in ss.net.place_index for p in marking):
            return None
        v = ss.net.marking_vector(marking)
    else:
        v = np.asarray(marking)
    if v.shape != (ss.net.n_places,) or (v < 0).any():
        return None
    if ss._packed is not None:
        return ss._packed.search.find(v)
    hits = np.flatnonzero(np.all(ss.markings == v, axis=1))
    return int(hits[0]) if hits.size else None


def explore(
    net: CompiledNet,
    max_states: int = MAX_STATES,
    progress: Callable[[int, int], None] | None = None,
    on_limit: Literal["raise", "partial"] = "partial",
) -> StateSpace:
    """Build the reachability graph of ``net`` from its initial marking.

    Args:
        net: the compiled net (inhibitor arcs and the strict capacity rule are honoured).
        max_states: stop once this many markings are found; the result then
            holds exactly ``max_states`` states and ``complete`` is False.
        progress: called as ``progress(n_states, n_edges)`` whenever the search
            hands back (every 2**20 states in C; to grow its buffers in numba),
            and at the end.
        on_limit: ``"partial"`` returns the partial graph, ``"raise"`` raises
            :class:`StateLimitReached` carrying it in ``.partial``.

    Returns:
        The :class:`StateSpace`.

    Raises:
        ValueError: ``max_states`` < 1 or ``on_limit`` unknown.
        StateLimitReached: the limit was hit and ``on_limit == "raise"``.
    """
    if on_limit not in ("raise", "partial"):
        raise ValueError(f"on_limit must be 'raise' or 'partial', got {on_limit!r}")
    prepared = prepare_search(net, max_states)
    if isinstance(prepared, StateSpace):
        ss = prepared
        if progress is not None:
            progress(ss.n_states, ss.n_edges)
    else:
        ss = finish_search(prepared, prepared.run(progress), progress)
    if not ss.complete and on_limit == "raise":
        raise StateLimitReached(int(max_states), partial=ss)
    return ss


def prepare_search(net: CompiledNet, max_states: int) -> StateSpace | CompiledSearch:
    """The first part of :func:`explore`: a tiny state space searched outright
    in plain Python, or the compiled search ready to run (its tables built:
    the Python part of its set-up). ``search.run(progress)`` then searches
    (in C, the GIL released, but for the hand-backs) and
    :func:`finish_search` makes the :class:`StateSpace`; the early search
    of ``rtm analyze`` runs the three on two threads."""
    if not 1 <= int(max_states) < 2**31:
        raise ValueError(f"max_states must be between 1 and 2**31 - 1, got {max_states}")
    from backend.analysis import native

    # Tiny spaces are searched in plain Python first: no compiled module to
    # import. Without the C library the compiled search means starting numba
    # (about a second), so the Python search is given a much larger budget.
    work = _SMALL_WORK if native.library() is None else _SMALL_WORK_C
    small = _explore_small(net, int(max_states), work)
    if small is not None:
        return small
    from backend.analysis.explore_compiled import CompiledSearch  # load when needed

    return CompiledSearch(net, int(max_states), first_edges=max(1, _BATCH_EDGES))


def finish_search(
    search: CompiledSearch, complete: bool, progress: Callable[[int, int], None] | None = None
) -> StateSpace:
    """The :class:`StateSpace` of a compiled search that has run (``complete``: to the end)."""
    net = search.net
    n, head = int(search.counters[0]), int(search.counters[1])
    search.trim()
    ss = StateSpace(
        net=net,
        src=search.src,
        dst=search.dst,
        transition=search.trans,
        complete=complete,
        parent_edge=search.parent,
        n_expanded=n if complete else head,
        packed=_Packed(search, n),
        indptr=search.rowptr,
    )
    if progress is not None:
        progress(ss.n_states, ss.n_edges)
    return ss


def _explore_small(net: CompiledNet, max_states: int, work: int) -> StateSpace | None:
    """The same search in plain Python on the kernel's arc tables, for small
    state spaces: no compiler to start. None once it outgrows its budget of
    ``work`` transition tests, and the compiled search takes over."""
    n_t = net.n_transitions
    if work // max(n_t, 1) < 2:
        return None  # too wide to expand even two markings: skip building its tables
    budget = work // max(n_t, 1)
    arcs = net.arc_pairs
    m0 = tuple(int(x) for x in net.m0)
    index = {m0: 0}
    rows, parent = [m0], [-1]
    src: list[int] = []
    dst: list[int] = []
    trs: list[int] = []
    head, complete = 0, True
    enabled = net.enabled
    while head < len(rows):
        m = rows[head]
        for t in range(n_t):
            if not enabled(m, t):
                continue
            succ = list(m)
            for p, d in arcs.delta[t]:
                succ[p] += d
            key = tuple(succ)
            j = index.get(key)
            if j is None:
                if len(rows) >= max_states:
                    complete = False
                    continue
                if len(rows) >= budget:
                    return None
                j = index[key] = len(rows)
                rows.append(key)
                parent.append(len(src))
            src.append(head)
            dst.append(j)
            trs.append(t)
        if not complete:
            break
        head += 1
    top = max((max(r) for r in rows), default=0) if net.n_places else 0
    dtype = next(d for d in _DTYPES if top <= np.iinfo(d).max)
    return StateSpace(
        net=net,
        markings=np.array(rows, dtype=dtype).reshape(len(rows), net.n_places),
        src=np.array(src, dtype=np.int32),
        dst=np.array(dst, dtype=np.int32),
        transition=np.array(trs, dtype=np.int16 if n_t < 2**15 else np.int32),
        complete=complete,
        parent_edge=np.array(parent, dtype=np.int64),
        n_expanded=len(rows) if complete else head,
    )

"""CompiledNet: the one successor kernel every explorer, simulator and the executor use.

The name-keyed :class:`~backend.petri.net.PetriNet` is compiled once into an
index-based, immutable net (as TAPAAL's verifypn and LoLA compile theirs).
Its memory is linear in the arcs: every relation is kept sparse, in CSR form
by transition (``*_ptr[t] : *_ptr[t+1]`` slices the arrays of transition t)
and, for the inputs, in CSC form by place:

* ``pre_csr``: input places and weights w(p, t) (normal arcs only),
* ``post_csr``: output places and weights w(t, p),
* ``inhibit_csr``: inhibitor places and weights (t is disabled while m(p) >= w),
* ``delta``: the net change C[p, t] = w(t, p) - w(p, t) where it is not 0,
  so firing is m' = m + C e_t (Murata 1989, eq. (6)),
* ``cap``: for each place p with a capacity that t adds tokens to, the
  largest m(p) that keeps the strict capacity rule, ``capacity[p] - C[p, t]``,
* ``consumers``: per place, the transitions it is an input of (CSC of pre),
  the candidates a search re-tests when the place gains tokens.

The firing rule (paper II.A; Murata 1989, sec. II): t is enabled at m when
m(p) >= w(p, t) on every input, m(p) < w on every inhibitor, and
m(p) + C[p, t] <= capacity(p) wherever t adds tokens to a bounded place.
Dense P x T matrices (:attr:`CompiledNet.pre`, ``post``, ``inhibit``, ``incidence``) are built
only on request and refused for large nets; algorithms that need them
(Farkas semiflows, least squares) run on small nets.

Markings are int64 vectors in place-index order.

>>> from backend.petri.net import PetriNet, Place, Transition, Arc
>>> net = PetriNet(places=[Place(id="a", initial_tokens=2), Place(id="b", capacity=1)],
...                transitions=[Transition(id="t")],
...                arcs=[Arc(source="a", target="t"), Arc(source="t", target="b")])
>>> cn = CompiledNet.from_net(net)
>>> cn.enabled(cn.m0, 0), cn.fire(cn.m0, 0).tolist()
(True, [1, 1])
>>> cn.enabled(cn.fire(cn.m0, 0), 0)  # b is full
False
"""

from __future__ import annotations

import itertools
import weakref
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from backend.petri.marking import OMEGA, Marking

if TYPE_CHECKING:  # compiled without the document models: any net of this shape will do
    from backend.petri.net import PetriNet

NO_CAPACITY = -1
# ArcKind.INHIBITOR's value: a StrEnum member equals its string, so an arc of
# either kind of net compares the same.
INHIBITOR = "inhibitor"
# Largest P x T product for which a dense matrix is built on request
# (16 M cells, 128 MiB of int64): past it, dense forms are refused.
DENSE_LIMIT = 1 << 24

Pairs = tuple[tuple[int, int], ...]


class TooLargeForDense(ValueError):
    """A dense P x T form was asked of a net too large for it."""


class Csr(NamedTuple):
    """One sparse relation in compressed rows: row r is ``index[ptr[r]:ptr[r+1]]``."""

    ptr: np.ndarray
    index: np.ndarray
    value: np.ndarray

    def row(self, r: int) -> tuple[np.ndarray, np.ndarray]:
        a, b = int(self.ptr[r]), int(self.ptr[r + 1])
        return self.index[a:b], self.value[a:b]

    def pairs(self) -> tuple[Pairs, ...]:
        """Every row as a tuple of (index, value) Python ints (for per-marking loops)."""
        idx, val, ptr = self.index.tolist(), self.value.tolist(), self.ptr.tolist()
        return tuple(
            tuple(zip(idx[a:b], val[a:b], strict=True)) for a, b in itertools.pairwise(ptr)
        )

    @property
    def rows(self) -> np.ndarray:
        """Row number of every entry (the COO form's row array)."""
        return np.repeat(np.arange(self.ptr.size - 1, dtype=np.int64), np.diff(self.ptr))


def _csr(rows: np.ndarray, cols: np.ndarray, vals: np.ndarray, n_rows: int) -> Csr:
    """CSR of (rows, cols, vals) with duplicate (row, col) entries summed and zeros dropped."""
    rows = np.asarray(rows, dtype=np.int64)
    cols = np.asarray(cols, dtype=np.int64)
    vals = np.asarray(vals, dtype=np.int64)
    if rows.size:
        width = int(cols.max()) + 1
        code = rows * width + cols
        uniq, inv = np.unique(code, return_inverse=True)
        summed = np.zeros(uniq.size, dtype=np.int64)
        np.add.at(summed, inv, vals)
        keep = summed != 0
        uniq, summed = uniq[keep], summed[keep]
        rows, cols, vals = uniq // width, uniq % width, summed
    ptr = np.zeros(n_rows + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=n_rows), out=ptr[1:])
    out = Csr(ptr, cols.astype(np.int32), vals)
    for a in out:
        a.setflags(write=False)
    return out


def _any_per_row(violated: np.ndarray, ptr: np.ndarray) -> np.ndarray:
    """OR of ``violated[..., ptr[r]:ptr[r+1]]`` for every row r (False for empty rows)."""
    n_rows = ptr.size - 1
    shape = (*violated.shape[:-1], n_rows)
    if violated.shape[-1] == 0:
        return np.zeros(shape, dtype=bool)
    # A trailing False column gives the empty rows at the end a valid start.
    pad = np.zeros((*violated.shape[:-1], 1), dtype=bool)
    v = np.concatenate([violated, pad], axis=-1)
    out = np.logical_or.reduceat(v, ptr[:-1], axis=-1)
    out[..., ptr[1:] == ptr[:-1]] = False
    return out


@dataclass(frozen=True, eq=False)
class CompiledNet:
    """The immutable, index-based net (see the module docstring for the arrays)."""

    place_ids: tuple[str, ...]
    transition_ids: tuple[str, ...]
    pre_csr: Csr
    post_csr: Csr
    inhibit_csr: Csr
    capacity: np.ndarray
    m0: np.ndarray

    @classmethod
    def from_net(cls, net: PetriNet) -> CompiledNet:
        """The compiled form of ``net``, built once per net object and then shared
        (both are immutable)."""
        hit = _COMPILED.get(id(net))
        if hit is not None and hit[0]() is net:
            return hit[1]
        out = cls._compile(net)
        _COMPILED[id(net)] = (weakref.ref(net), out)
        weakref.finalize(net, _COMPILED.pop, id(net), None)
        return out

    @classmethod
    def _compile(cls, net: PetriNet) -> CompiledNet:
        places = net.place_ids
        transitions = net.transition_ids
        p_index = {p: i for i, p in enumerate(places)}
        t_index = {t: j for j, t in enumerate(transitions)}
        lists: dict[str, tuple[list[int], list[int], list[int]]] = {
            k: ([], [], []) for k in ("pre", "post", "inhibit")
        }
        for arc in net.arcs:
            if arc.source in p_index:
                rel = lists["inhibit" if arc.kind == INHIBITOR else "pre"]
                t, p = t_index[arc.target], p_index[arc.source]
            else:
                rel = lists["post"]
                t, p = t_index[arc.source], p_index[arc.target]
            rel[0].append(t)
            rel[1].append(p)
            rel[2].append(arc.weight)
        n_t = len(transitions)
        rel = {k: _csr(*v, n_t) for k, v in lists.items()}
        capacity = np.array(
            [NO_CAPACITY if p.capacity is None else p.capacity for p in net.places], dtype=np.int64
        )
        m0 = np.array([p.initial_tokens for p in net.places], dtype=np.int64)
        for arr in (capacity, m0):
            arr.setflags(write=False)
        return cls(places, transitions, rel["pre"], rel["post"], rel["inhibit"], capacity, m0)

    # ------------------------------------------------------------ sizes, names
    @property
    def n_places(self) -> int:
        return len(self.place_ids)

    @property
    def n_transitions(self) -> int:
        return len(self.transition_ids)

    @property
    def n_arcs(self) -> int:
        return int(self.pre_csr.index.size + self.post_csr.index.size + self.inhibit_csr.index.size)

    @cached_property
    def place_index(self) -> dict[str, int]:
        return {p: i for i, p in enumerate(self.place_ids)}

    @cached_property
    def transition_index(self) -> dict[str, int]:
        return {t: j for j, t in enumerate(self.transition_ids)}

    # ------------------------------------------------------- derived relations
    @cached_property
    def delta(self) -> Csr:
        """C[:, t] per transition, sparse (Murata 1989, eq. (6))."""
        rows = np.concatenate([self.pre_csr.rows, self.post_csr.rows])
        cols = np.concatenate([self.pre_csr.index, self.post_csr.index])
        vals = np.concatenate([-self.pre_csr.value, self.post_csr.value])
        return _csr(rows, cols, vals, self.n_transitions)

    @cached_property
    def cap(self) -> Csr:
        """Per transition, (p, capacity[p] - C[p, t]) for bounded places it adds to."""
        d = self.delta
        rows = d.rows
        cap = self.capacity[d.index]
        keep = (d.value > 0) & (cap != NO_CAPACITY)
        idx = d.index[keep]
        limit = cap[keep] - d.value[keep]
        ptr = np.zeros(self.n_transitions + 1, dtype=np.int64)
        np.cumsum(np.bincount(rows[keep], minlength=self.n_transitions), out=ptr[1:])
        out = Csr(ptr, idx.astype(np.int32), limit.astype(np.int64))
        for a in out:
            a.setflags(write=False)
        return out

    @cached_property
    def consumers(self) -> Csr:
        """Per place, the transitions it is an input of, with the weight (CSC of pre)."""
        order = np.argsort(self.pre_csr.index, kind="stable")
        places = self.pre_csr.index[order]
        ptr = np.zeros(self.n_places + 1, dtype=np.int64)
        np.cumsum(np.bincount(places, minlength=self.n_places), out=ptr[1:])
        out = Csr(ptr, self.pre_csr.rows[order].astype(np.int32), self.pre_csr.value[order])
        for a in out:
            a.setflags(write=False)
        return out

    @cached_property
    def has_inhibitors(self) -> bool:
        return bool(self.inhibit_csr.index.size)

    @cached_property
    def has_capacities(self) -> bool:
        return bool((self.capacity != NO_CAPACITY).any())

    @cached_property
    def arc_pairs(self) -> ArcPairs:
        """The relations as tuples of Python ints, for loops over one marking."""
        return ArcPairs(
            self.pre_csr.pairs(), self.inhibit_csr.pairs(), self.cap.pairs(), self.delta.pairs()
        )

    # ---------------------------------------------------------- firing rule
    def enabled(self, m: np.ndarray | list[int], t: int) -> bool:
        """Whether transition ``t`` is enabled at marking vector ``m``."""
        arcs = self.arc_pairs
        return (
            all(m[p] >= w for p, w in arcs.pre[t])
            and all(m[p] < w for p, w in arcs.inhibit[t])
            and all(m[p] <= lim for p, lim in arcs.cap[t])
        )

    def enabled_mask(self, m: np.ndarray) -> np.ndarray:
        """Boolean vector over transitions: which are enabled at marking m.

        ``m`` may also be a (k, n_places) batch; the result is then
        (k, n_transitions). Cost O(k * arcs).
        """
        m = np.asarray(m)
        bad = _any_per_row(m[..., self.pre_csr.index] < self.pre_csr.value, self.pre_csr.ptr)
        if self.has_inhibitors:
            bad |= _any_per_row(
                m[..., self.inhibit_csr.index] >= self.inhibit_csr.value, self.inhibit_csr.ptr
            )
        if self.cap.index.size:
            bad |= _any_per_row(m[..., self.cap.index] > self.cap.value, self.cap.ptr)
        return ~bad

    def fire(self, m: np.ndarray, t: int) -> np.ndarray:
        """m + C[:, t] as a new vector; the caller checks enabledness."""
        out = np.array(m, dtype=np.int64)
        idx, val = self.delta.row(t)
        out[idx] += val
        return out

    def enabling_degree(self, m: np.ndarray, t: int) -> np.ndarray:
        """min over inputs of floor(m(p) / w(p, t)) for markings m (k, P); 1 without inputs.

        The number of concurrent firings under infinite-server semantics
        (Ajmone Marsan et al. 1995, sec. 2.3).
        """
        m = np.atleast_2d(m)
        idx, w = self.pre_csr.row(t)
        if idx.size == 0:
            return np.ones(m.shape[0], dtype=np.int64)
        return np.min(m[:, idx] // w, axis=1)

    # -------------------------------------------------- dense, small nets only
    def _dense(self, rel: Csr, n_rows: int, n_cols: int) -> np.ndarray:
        if n_rows * n_cols > DENSE_LIMIT:
            raise TooLargeForDense(
                f"net of {self.n_places} places and {self.n_transitions} transitions is too "
                f"large for a dense matrix ({n_rows * n_cols} cells > {DENSE_LIMIT})"
            )
        out = np.zeros((n_cols, n_rows), dtype=np.int64)
        out[rel.rows, rel.index] = rel.value
        out = np.ascontiguousarray(out.T)
        out.setflags(write=False)
        return out

    @cached_property
    def pre(self) -> np.ndarray:
        """Dense pre[p, t] (small nets only)."""
        return self._dense(self.pre_csr, self.n_places, self.n_transitions)

    @cached_property
    def post(self) -> np.ndarray:
        """Dense post[p, t] (small nets only)."""
        return self._dense(self.post_csr, self.n_places, self.n_transitions)

    @cached_property
    def inhibit(self) -> np.ndarray:
        """Dense inhibitor weights [p, t], 0 where there is no arc (small nets only)."""
        return self._dense(self.inhibit_csr, self.n_places, self.n_transitions)

    @cached_property
    def incidence(self) -> np.ndarray:
        """Dense C = post - pre, (P, T) (small nets only)."""
        return self._dense(self.delta, self.n_places, self.n_transitions)

    @property
    def small_enough_for_dense(self) -> bool:
        return self.n_places * self.n_transitions <= DENSE_LIMIT

    # ------------------------------------------------------------ markings
    def marking_vector(self, marking: Marking) -> np.ndarray:
        v = np.zeros(self.n_places, dtype=np.int64)
        for place, n in marking.items():
            if n is OMEGA:
                raise ValueError(f"place {place!r}: omega has no integer vector form")
            v[self.place_index[place]] = n
        return v

    def marking_from_vector(self, v: np.ndarray) -> Marking:
        return Marking({self.place_ids[i]: int(v[i]) for i in np.flatnonzero(v)})


# id(net) -> (weak reference to the net, its compiled form)
_COMPILED: dict[int, tuple[weakref.ref[PetriNet], CompiledNet]] = {}


class ArcPairs(NamedTuple):
    """Per transition: (place, weight) inputs, inhibitors, (place, limit) capacity
    checks and (place, change) deltas, as Python ints."""

    pre: tuple[Pairs, ...]
    inhibit: tuple[Pairs, ...]
    cap: tuple[Pairs, ...]
    delta: tuple[Pairs, ...]

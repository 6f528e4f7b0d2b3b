"""CompiledNet: the index-based, immutable form every analysis runs on.

The name-keyed :class:`~backend.petri.net.PetriNet` is compiled once into
index maps and dense numpy matrices (as TAPAAL's verifypn compiles its net):

* ``pre[p, t]``  = w(p, t), the input weights (normal arcs only),
* ``post[p, t]`` = w(t, p), the output weights,
* ``incidence``  = post - pre, so that the state equation reads
  m' = m + incidence @ sigma (Murata 1989, eq. (6)),
* ``inhibit[p, t]`` = inhibitor weight (0 where there is no inhibitor arc),
* ``capacity[p]`` = capacity, or -1 where the place is unbounded by design.

Markings are int64 vectors in place-index order.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from backend.petri.marking import OMEGA, Marking
from backend.petri.net import ArcKind, PetriNet

NO_CAPACITY = -1


@dataclass(frozen=True, eq=False)
class CompiledNet:
    place_ids: tuple[str, ...]
    transition_ids: tuple[str, ...]
    pre: np.ndarray
    post: np.ndarray
    inhibit: np.ndarray
    capacity: np.ndarray
    m0: np.ndarray

    @classmethod
    def from_net(cls, net: PetriNet) -> CompiledNet:
        places = net.place_ids
        transitions = net.transition_ids
        p_index = {p: i for i, p in enumerate(places)}
        t_index = {t: j for j, t in enumerate(transitions)}
        shape = (len(places), len(transitions))
        pre = np.zeros(shape, dtype=np.int64)
        post = np.zeros(shape, dtype=np.int64)
        inhibit = np.zeros(shape, dtype=np.int64)
        for arc in net.arcs:
            if arc.source in p_index:
                target = inhibit if arc.kind is ArcKind.INHIBITOR else pre
                target[p_index[arc.source], t_index[arc.target]] += arc.weight
            else:
                post[p_index[arc.target], t_index[arc.source]] += arc.weight
        capacity = np.array(
            [NO_CAPACITY if p.capacity is None else p.capacity for p in net.places], dtype=np.int64
        )
        m0 = np.array([p.initial_tokens for p in net.places], dtype=np.int64)
        for arr in (pre, post, inhibit, capacity, m0):
            arr.setflags(write=False)
        return cls(places, transitions, pre, post, inhibit, capacity, m0)

    @property
    def n_places(self) -> int:
        return len(self.place_ids)

    @property
    def n_transitions(self) -> int:
        return len(self.transition_ids)

    @cached_property
    def place_index(self) -> dict[str, int]:
        return {p: i for i, p in enumerate(self.place_ids)}

    @cached_property
    def transition_index(self) -> dict[str, int]:
        return {t: j for j, t in enumerate(self.transition_ids)}

    @cached_property
    def incidence(self) -> np.ndarray:
        c = self.post - self.pre
        c.setflags(write=False)
        return c

    @cached_property
    def has_inhibitors(self) -> bool:
        return bool(self.inhibit.any())

    @cached_property
    def has_capacities(self) -> bool:
        return bool((self.capacity != NO_CAPACITY).any())

    def enabled_mask(self, m: np.ndarray) -> np.ndarray:
        """Boolean vector over transitions: which are enabled at marking m.

        ``m`` may also be a (k, n_places) batch; the result is then (k, n_transitions).
        """
        m = np.asarray(m)
        ok = np.all(m[..., :, None] >= self.pre, axis=-2)
        if self.has_inhibitors:
            inh = self.inhibit > 0
            ok &= ~np.any(inh & (m[..., :, None] >= self.inhibit), axis=-2)
        if self.has_capacities:
            capped = self.capacity != NO_CAPACITY
            after = m[..., :, None] + self.incidence
            over = capped[:, None] & (after > self.capacity[:, None])
            ok &= ~np.any(over, axis=-2)
        return ok

    def fire(self, m: np.ndarray, t: int) -> np.ndarray:
        """m + C[:, t]; the caller checks enabledness."""
        return m + self.incidence[:, t]

    def marking_vector(self, marking: Marking) -> np.ndarray:
        v = np.zeros(self.n_places, dtype=np.int64)
        for place, n in marking.items():
            if n is OMEGA:
                raise ValueError(f"place {place!r}: omega has no integer vector form")
            v[self.place_index[place]] = n
        return v

    def marking_from_vector(self, v: np.ndarray) -> Marking:
        return Marking({self.place_ids[i]: int(v[i]) for i in np.flatnonzero(v)})

"""Compact, exact keys for markings, used by the reachability search to dedupe states.

A marking is packed into one or more 64-bit words: every *key place* gets a
bit field wide enough for the largest count seen so far (widened on the fly
by :class:`KeyCodec.widened`), fields never straddle a word, so firing a
transition t is one word-wise addition of the packed column ``C[:, t]``
(modulo 2**64, exact because every field stays inside its width).

Not every place needs a field. Every reachable marking satisfies
m = m0 + C sigma (state equation, Murata 1989, eq. (6)), so for any P-flow
y (y^T C = 0, Murata 1989, sec. V-B) y . m = y . m0. If a place q has a
flow with y_q != 0 whose other entries lie on the key places, the key
places determine m(q), and q can be left out of the key without merging two
distinct reachable markings. :func:`key_places` takes the pivot places of
the exact sparse elimination of :mod:`backend.analysis.flow_basis`: every
other place is the free place of one basis flow whose other entries are all
pivots, so rank(C) fields are enough, found in time linear in the arcs on
chain-like nets and without a dense matrix. The dining philosophers (5N
places) need only 3N one-bit fields this way. (The search does not drop
places so: decoding a dropped place would take its flow at every state; it
keys what follows instead.)

A *state-machine component* needs fewer bits still (Pastor and Cortadella,
"Efficient encoding schemes for symbolic analysis of Petri nets", DATE
1998, sec. 3; LoLA and TAPAAL compress markings by place invariants the
same way). Let S be a set of places such that every transition t has as
many input arcs from S as output arcs into S, at most one of each, and of
equal weight. Then the indicator vector y = 1_S satisfies y^T C = 0, a
P-semiflow (Murata 1989, sec. V-B), so every reachable m has
sum_{p in S} m(p) = sum_{p in S} m0(p). When that sum is 1, the counts are
non-negative integers summing to one: exactly one place of S holds one
token, all others none. :func:`state_machine_components` finds disjoint
such sets, and :class:`KeyCodec` gives each one field of
ceil(log2 |S|) bits holding the position of the marked place in S. The
field is linear in m (``sum_i i * m(S[i])``), so firing t still adds a
constant, ``C[:, t]`` weighted by the positions: for a transition moving
the token from S[i] to S[j] that is j - i, and a transition is enabled on
S exactly when the field equals its input's position. A ring of n places
with one token needs ceil(log2 n) bits instead of n. The places of a state
machine with k > 1 tokens keep their own fields, of bit_length(k) bits from
the start (:func:`state_machines`); every other place starts at the bits
of its count in m0 and widens when a count outgrows it.
"""

from __future__ import annotations

import numpy as np

from backend.analysis.flow_basis import p_flow_basis
from backend.petri.compiled import CompiledNet

WORD_BITS = 64
# Times the growth of a state machine from one seed starts again without its
# last choice (state_machines).
_RETRIES = 16


def key_places(net: CompiledNet) -> np.ndarray:
    """Indices of places whose counts determine every reachable marking.

    The pivot places of the exact elimination of y^T C = 0
    (:func:`~backend.analysis.flow_basis.p_flow_basis`): rank(C) of them.
    Places whose incidence row is zero are free there (their unit vector is
    a flow: they never change). When the elimination outgrows its budget,
    every place that changes is kept, which is always safe.

    Args:
        net: the compiled net.

    Returns:
        Sorted int64 array of place indices.
    """
    basis = p_flow_basis(net)
    if basis is None:
        return np.unique(net.delta.index).astype(np.int64)
    return basis.pivots.astype(np.int64)


def state_machine_components(
    net: CompiledNet, max_steps: int | None = None
) -> tuple[np.ndarray, ...]:
    """Disjoint sets of places that hold exactly one token between them in
    every reachable marking (state-machine components; module docstring).

    The first part of :func:`state_machines`.
    """
    return state_machines(net, max_steps)[0]


def state_machines(
    net: CompiledNet, max_steps: int | None = None
) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
    """The one-token state-machine components of ``net``, and bounds that
    state machines with more tokens prove.

    Each candidate is grown from a marked place, in index order: a place in
    S obliges every transition that takes from it to put the token back on
    one place of S, and every transition that puts a token on it to take
    one from S; a place that is the only way to meet such an obligation
    joins S, and a transition that leaves a choice is settled last (its
    first free place). The grown set is then checked (the proof, see
    :func:`is_state_machine_component`); when it fails, or an obligation
    cannot be met, the growth starts again with the place of the last
    choice left out (chronological backtracking, at most
    ``_RETRIES`` times a seed), and a seed that still fails is dropped.
    A first pass grows from places holding one token through unmarked
    places only: the components. A second pass grows from the marked places
    left, through any place: a state machine S holding k tokens bounds each
    of its places by k (1_S is a P-semiflow: m(p) <= 1_S . m = 1_S . m0),
    so their fields start wide enough and never widen (Murata 1989,
    sec. V-B: structural boundedness by a covering invariant). Growing costs
    O(arcs touched) per candidate, ``max_steps`` (default 8 x (arcs +
    places)) in all.

    Args:
        net: the compiled net.
        max_steps: the work budget of the whole search.

    Returns:
        ``(components, bound)``: one sorted int64 array of places per
        component (a place's position in it is its code in the key), and
        per place the token count of the state machine that bounds it, 0
        where none was found.
    """
    arcs = _ArcLists(net)
    owned = bytearray(net.n_places)
    budget = 8 * (net.n_arcs + net.n_places) if max_steps is None else max_steps
    m0 = np.asarray(net.m0)
    found = []
    bound = np.zeros(net.n_places, dtype=np.int64)
    for one_token, starts in ((True, m0 == 1), (False, m0 > 0)):
        for p0 in np.flatnonzero(starts).tolist():
            if owned[p0] or budget <= 0:
                continue
            members, steps = arcs.grow_with_retries(p0, owned, budget, not one_token)
            budget -= steps
            if members is None or len(members) < 2:
                continue
            if one_token:  # grown from one token through unmarked places: it holds one
                found.append(np.array(sorted(members), dtype=np.int64))
            else:
                bound[list(members)] = sum(arcs.m0[p] for p in members)
            for p in members:
                owned[p] = 1
    return tuple(found), bound


def is_state_machine_component(net: CompiledNet, places: np.ndarray) -> bool:
    """Whether ``places`` pass the component test, which proves that exactly
    one of them is marked, with one token, in every reachable marking.

    True when the places' initial tokens sum to 1 and every transition has
    as many input arcs from them as output arcs into them, at most one of
    each, of equal weight: then their indicator vector is a P-semiflow
    (y^T C = 0) with y . m0 = 1 (Murata 1989, sec. V-B; Pastor and
    Cortadella 1998, sec. 3), and the counts, non-negative integers summing
    to 1, are one 1 and zeros.
    """
    members = {int(p) for p in places}
    arcs = _ArcLists(net)
    return sum(arcs.m0[p] for p in members) == 1 and arcs.moves_within(members)


class _ArcLists:
    """The net's arcs as Python lists, for the component search's loops."""

    def __init__(self, net: CompiledNet) -> None:
        pre, post = net.pre_csr, net.post_csr
        self.m0 = np.asarray(net.m0).tolist()
        self.pre = (pre.ptr.tolist(), pre.index.tolist(), pre.value.tolist())
        self.post = (post.ptr.tolist(), post.index.tolist(), post.value.tolist())
        self.takers = (net.consumers.ptr.tolist(), net.consumers.index.tolist())
        order = np.argsort(post.index, kind="stable")  # producers: the CSC of post
        ptr = np.zeros(net.n_places + 1, dtype=np.int64)
        np.cumsum(np.bincount(post.index, minlength=net.n_places), out=ptr[1:])
        self.givers = (ptr.tolist(), post.rows[order].tolist())

    def grow_with_retries(
        self, p0: int, owned: bytearray, budget: int, through_marked: bool
    ) -> tuple[set[int] | None, int]:
        """A checked state machine through ``p0`` (see :func:`state_machines`)
        or None, and the steps spent."""
        avoid: set[int] = set()
        spent = 0
        for _ in range(_RETRIES):
            members, steps, guess = self.grow(p0, owned, budget - spent, through_marked, avoid)
            spent += steps
            if members is not None and self.moves_within(members):
                break
            members = None
            if guess is None or spent > budget:
                break
            avoid.add(guess)
        return members, spent

    def grow(
        self, p0: int, owned: bytearray, budget: int, through_marked: bool, avoid: set[int]
    ) -> tuple[set[int] | None, int, int | None]:
        """The places a state machine through ``p0`` must hold (through marked
        places too, or unmarked ones only; never those of ``avoid``), the
        steps spent, and the place of the last choice made (None: none was).
        None for the places when an obligation cannot be met, or the budget
        ran out."""
        m0 = self.m0
        members, queue, choices, steps, guess = {p0}, [p0], [], 0, None
        # A taker of q must give to S, a giver to q must take from S.
        sides = ((self.takers, self.post), (self.givers, self.pre))
        while queue or choices:
            while queue:
                q = queue.pop()
                for (t_ptr, t_of), (ptr, idx, _) in sides:
                    for a in range(t_ptr[q], t_ptr[q + 1]):
                        t = t_of[a]
                        other = idx[ptr[t] : ptr[t + 1]]
                        steps += 1 + len(other)
                        hits = len(members.intersection(other))
                        if hits > 1:
                            return None, steps, guess
                        if hits:
                            continue
                        free = [
                            r
                            for r in other
                            if not owned[r] and (through_marked or m0[r] == 0) and r not in avoid
                        ]
                        if not free:
                            return None, steps, guess
                        if len(free) == 1:
                            members.add(free[0])
                            queue.append(free[0])
                        else:
                            choices.append(free)
                if steps > budget:
                    return None, steps, guess
            while choices:
                free = choices.pop()
                if not any(r in members for r in free):
                    guess = free[0]
                    members.add(guess)
                    queue.append(guess)
                    break
        return members, steps, guess

    def moves_within(self, places: set[int]) -> bool:
        """Whether every transition has as many input arcs from ``places`` as
        output arcs into them, at most one of each, of equal weight."""
        touching = {
            t_of[a]
            for t_ptr, t_of in (self.takers, self.givers)
            for p in places
            for a in range(t_ptr[p], t_ptr[p + 1])
        }
        for t in touching:
            ends = []
            for ptr, idx, w in (self.pre, self.post):
                ends.append([w[a] for a in range(ptr[t], ptr[t + 1]) if idx[a] in places])
            if len(ends[0]) > 1 or ends[0] != ends[1]:
                return False
        return True


class KeyCodec:
    """Field layout of a key over ``n_words`` 64-bit words.

    Every place of ``places`` has a bit field holding its count; every
    component (a state-machine component, see the module docstring) one
    field holding the position of its marked place.

    Args:
        places: indices of the counted places (into the full marking vector).
        widths: bits per counted place, each in 1..64.
        components: disjoint int64 arrays of places, none of them in ``places``.
    """

    def __init__(
        self, places: np.ndarray, widths: np.ndarray, components: tuple[np.ndarray, ...] = ()
    ) -> None:
        self.places = np.asarray(places, dtype=np.int64)
        self.widths = np.asarray(widths, dtype=np.int64)
        self.components = tuple(np.asarray(c, dtype=np.int64) for c in components)
        self.comp_widths = np.array(
            [max(1, (c.size - 1).bit_length()) for c in self.components], dtype=np.int64
        )
        n = self.places.size
        word = np.zeros(n + len(self.components), dtype=np.int64)
        shift = np.zeros(word.size, dtype=np.uint64)
        used = _best_fit(np.concatenate([self.widths, self.comp_widths]), word, shift)
        self.word, self.shift = word[:n], shift[:n]
        self.comp_word, self.comp_shift = word[n:], shift[n:]
        self.n_words = max(1, len(used))
        self.key_bits = used[0] if len(used) == 1 else WORD_BITS  # bits a 1-word key uses
        self.max_value = {
            int(p): (1 << int(w)) - 1 for p, w in zip(self.places, self.widths, strict=True)
        }
        self.dtype = (
            np.dtype(np.uint64) if self.n_words == 1 else np.dtype((np.void, 8 * self.n_words))
        )

    @property
    def field_max(self) -> np.ndarray:
        """Largest count each key place's field holds (int64, so at most 2**63 - 1)."""
        w = np.minimum(self.widths, 63).astype(np.uint64)
        return ((np.uint64(1) << w) - np.uint64(1)).astype(np.int64)

    @property
    def comp_mask(self) -> np.ndarray:
        """(n_components,) uint64 mask of each component's field, below its shift."""
        return (np.uint64(1) << self.comp_widths.astype(np.uint64)) - np.uint64(1)

    @classmethod
    def initial(
        cls, places: np.ndarray, m0: np.ndarray, components: tuple[np.ndarray, ...] = ()
    ) -> KeyCodec:
        widths = [max(1, int(m0[p]).bit_length()) for p in places]
        return cls(places, np.array(widths, dtype=np.int64), components)

    @classmethod
    def for_net(cls, net: CompiledNet) -> KeyCodec:
        """The layout of a search of ``net``: a field per state-machine
        component, a bit field for every other place, as wide as its count
        in m0 or its proven bound needs (:func:`state_machines`)."""
        components, bound = state_machines(net)
        counted = np.ones(net.n_places, dtype=bool)
        for c in components:
            counted[c] = False
        places = np.flatnonzero(counted).astype(np.int64)
        return cls.initial(places, np.maximum(np.asarray(net.m0), bound), components)

    def place_fields(self, n_places: int) -> tuple[np.ndarray, ...]:
        """Per place of the marking: ``(word, shift, weight, largest count)``.

        A place p adds ``weight[p] * m(p) << shift[p]`` to word ``word[p]``
        of the key: weight 1 for a counted place, the place's position in
        its component otherwise (whose largest count is 1)."""
        word = np.zeros(n_places, dtype=np.int64)
        shift = np.zeros(n_places, dtype=np.uint64)
        weight = np.ones(n_places, dtype=np.int64)
        most = np.zeros(n_places, dtype=np.int64)
        word[self.places], shift[self.places], most[self.places] = (
            self.word,
            self.shift,
            self.field_max,
        )
        for k, c in enumerate(self.components):
            word[c], shift[c], most[c] = self.comp_word[k], self.comp_shift[k], 1
            weight[c] = np.arange(c.size)
        return word, shift, weight, most

    def holds(self, v: np.ndarray) -> bool:
        """Whether marking vector ``v`` has one token on exactly one place of
        every component (every reachable marking does; others have no key)."""
        return all(int(v[c].sum()) == 1 and int(v[c].max()) == 1 for c in self.components)

    def widened(self, need: dict[int, int]) -> KeyCodec:
        """A codec whose field for place p holds ``need[p]`` (plus one spare bit
        when a field grows a second time, so growth costs O(log bound) re-encodings)."""
        widths = self.widths.copy()
        for i, p in enumerate(self.places):
            v = need.get(int(p))
            if v is not None and v > self.max_value[int(p)]:
                widths[i] = min(WORD_BITS, max(int(v).bit_length(), widths[i] + 1))
        return KeyCodec(self.places, widths, self.components)

    def encode(self, cols: np.ndarray) -> np.ndarray:
        """Keys of the markings stored column-wise in ``cols`` (n_places, k);
        each must satisfy :meth:`holds`."""
        k = cols.shape[1]
        words = np.zeros((k, self.n_words), dtype=np.uint64)
        tmp = np.empty(k, dtype=np.uint64)
        for i, p in enumerate(self.places):
            np.left_shift(cols[p].astype(np.uint64), self.shift[i], out=tmp)
            words[:, self.word[i]] |= tmp
        for i, c in enumerate(self.components):
            code = np.arange(c.size, dtype=np.int64) @ cols[c].astype(np.int64)
            np.left_shift(code.astype(np.uint64), self.comp_shift[i], out=tmp)
            words[:, self.comp_word[i]] |= tmp
        return self._as_keys(words)

    def delta(self, column: np.ndarray) -> np.ndarray:
        """Word-wise packed change of one transition column (mod 2**64)."""
        acc = [0] * self.n_words
        for i, p in enumerate(self.places):
            v = int(column[p])
            if v:
                acc[int(self.word[i])] += v << int(self.shift[i])
        for i, c in enumerate(self.components):
            v = int(np.arange(c.size, dtype=np.int64) @ np.asarray(column)[c])
            acc[int(self.comp_word[i])] += v << int(self.comp_shift[i])
        return np.array([a % (1 << WORD_BITS) for a in acc], dtype=np.uint64)

    def add(self, keys: np.ndarray, delta: np.ndarray) -> np.ndarray:
        if self.n_words == 1:
            return keys + delta[0]
        words = keys.view(np.uint64).reshape(-1, self.n_words) + delta
        return self._as_keys(words)

    def _as_keys(self, words: np.ndarray) -> np.ndarray:
        if self.n_words == 1:
            return words[:, 0].copy()
        return np.ascontiguousarray(words).view(self.dtype).ravel()


def _best_fit(widths: np.ndarray, word: np.ndarray, shift: np.ndarray) -> list[int]:
    """Place fields of ``widths`` bits into 64-bit words, widest first; fills
    ``word``/``shift`` and returns the bits used per word.

    Each field goes to the fullest word it still fits (best fit, Johnson 1974's
    bin packing), from buckets of words by free room, so a layout costs
    O(fields x 64) at worst and O(fields) for a run of equal widths; a field
    never straddles two words.
    """
    used: list[int] = []
    room: list[list[int]] = [[] for _ in range(WORD_BITS + 1)]  # words by free bits
    order = np.argsort(-widths, kind="stable")
    i = 0
    while i < order.size:
        w = int(widths[order[i]])
        j = i
        while j < order.size and int(widths[order[j]]) == w:
            j += 1
        k = i
        while k < j:  # reuse partly filled words, fullest first
            free = next((f for f in range(w, WORD_BITS + 1) if room[f]), None)
            if free is None:
                break
            wd = room[free].pop()
            word[order[k]], shift[order[k]] = wd, used[wd]
            used[wd] += w
            if WORD_BITS - used[wd]:
                room[WORD_BITS - used[wd]].append(wd)
            k += 1
        per = WORD_BITS // w  # the rest: fresh words of `per` fields each
        rest = order[k:j]
        first = len(used)
        slot = np.arange(rest.size)
        word[rest] = first + slot // per
        shift[rest] = ((slot % per) * w).astype(np.uint64)
        n_new = -(-rest.size // per)
        used.extend([per * w] * n_new)
        if n_new and rest.size % per:
            used[-1] = (rest.size % per) * w
        for wd in range(first, first + n_new):
            if WORD_BITS - used[wd]:
                room[WORD_BITS - used[wd]].append(wd)
        i = j
    return used

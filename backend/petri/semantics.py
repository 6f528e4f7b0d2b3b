"""The firing rule on name-keyed markings (paper II.A; Murata 1989, II).

A transition t is enabled at x when every input place holds at least w(p, t)
tokens, every inhibitor place holds fewer than its inhibitor weight, and
firing would not exceed any place capacity (the strict capacity rule).
Firing gives x'(p) = x(p) - w(p, t) + w(t, p).

This module is the name-keyed face of the one successor kernel,
:class:`~backend.petri.compiled.CompiledNet` (compiled once per net): it
reads the kernel's arc tables and adds what markings with names need,
omega (Karp-Miller: omega satisfies any input arc, blocks any inhibitor
and never exceeds a capacity) and a reason naming the place at fault.
"""

from __future__ import annotations

from backend.petri.compiled import CompiledNet
from backend.petri.errors import NotEnabled
from backend.petri.marking import OMEGA, Marking
from backend.petri.net import PetriNet


def why_not_enabled(net: PetriNet, marking: Marking, transition_id: str) -> str | None:
    """Return None when enabled, else a short reason naming the place at fault."""
    net.transition(transition_id)
    cn = CompiledNet.from_net(net)
    t = cn.transition_index[transition_id]
    arcs, names = cn.arc_pairs, cn.place_ids
    for i, w in arcs.pre[t]:
        n = marking[names[i]]
        if n is not OMEGA and n < w:
            return f"place {names[i]!r} holds {n} token(s), needs {w}"
    for i, w in arcs.inhibit[t]:
        n = marking[names[i]]
        if n is OMEGA or n >= w:
            return f"inhibitor place {names[i]!r} holds {n} token(s), must hold fewer than {w}"
    for i, limit in arcs.cap[t]:
        n = marking[names[i]]
        if n is not OMEGA and n > limit:
            return f"place {names[i]!r} would exceed its capacity {int(cn.capacity[i])}"
    return None


def is_enabled(net: PetriNet, marking: Marking, transition_id: str) -> bool:
    return why_not_enabled(net, marking, transition_id) is None


def enabled_transitions(net: PetriNet, marking: Marking) -> list[str]:
    return [t.id for t in net.transitions if is_enabled(net, marking, t.id)]


def fire(net: PetriNet, marking: Marking, transition_id: str) -> Marking:
    """Fire ``transition_id`` at ``marking`` and return the new marking.

    Raises:
        NotEnabled: the transition is not enabled at ``marking``.

    >>> from backend.petri.net import PetriNet, Place, Transition, Arc
    >>> net = PetriNet(places=[Place(id="a", initial_tokens=1), Place(id="b")],
    ...                transitions=[Transition(id="t")],
    ...                arcs=[Arc(source="a", target="t"), Arc(source="t", target="b")])
    >>> fire(net, Marking(net.initial_marking()), "t")
    Marking({b: 1})
    """
    reason = why_not_enabled(net, marking, transition_id)
    if reason is not None:
        raise NotEnabled(transition_id, reason)
    cn = CompiledNet.from_net(net)
    tokens = marking.as_dict()
    for i, d in cn.arc_pairs.delta[cn.transition_index[transition_id]]:
        place = cn.place_ids[i]
        n = tokens.get(place, 0)
        if n is not OMEGA:
            tokens[place] = n + d
    return Marking(tokens)

"""The firing rule on name-keyed markings (paper II.A; Murata 1989, II).

A transition t is enabled at x when every input place holds at least w(p, t)
tokens, every inhibitor place holds fewer than its inhibitor weight, and
firing would not exceed any place capacity (the strict capacity rule).
Firing gives x'(p) = x(p) - w(p, t) + w(t, p). Analyses use the vectorised
form in :mod:`backend.petri.compiled`; this module is the reference the
executor and tests use.
"""

from __future__ import annotations

from backend.petri.errors import NotEnabled
from backend.petri.marking import OMEGA, Marking
from backend.petri.net import PetriNet


def why_not_enabled(net: PetriNet, marking: Marking, transition_id: str) -> str | None:
    """Return None when enabled, else a short reason naming the place at fault."""
    for place, w in net.preset(transition_id).items():
        n = marking[place]
        if n is not OMEGA and n < w:
            return f"place {place!r} holds {n} token(s), needs {w}"
    for place, w in net.inhibitors(transition_id).items():
        n = marking[place]
        if n is OMEGA or n >= w:
            return f"inhibitor place {place!r} holds {n} token(s), must hold fewer than {w}"
    pre = net.preset(transition_id)
    for place, w in net.postset(transition_id).items():
        cap = net.place(place).capacity
        n = marking[place]
        if cap is not None and n is not OMEGA and n - pre.get(place, 0) + w > cap:
            return f"place {place!r} would exceed its capacity {cap}"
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
    net.transition(transition_id)
    reason = why_not_enabled(net, marking, transition_id)
    if reason is not None:
        raise NotEnabled(transition_id, reason)
    tokens = marking.as_dict()
    for place, w in net.preset(transition_id).items():
        if tokens.get(place, 0) is not OMEGA:
            tokens[place] = tokens.get(place, 0) - w
    for place, w in net.postset(transition_id).items():
        if tokens.get(place, 0) is not OMEGA:
            tokens[place] = tokens.get(place, 0) + w
    return Marking(tokens)

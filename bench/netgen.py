"""Net generators for the reachability benchmark (a copy lives in tests/analysis/netgen.py).

``philosophers(n)`` is the Model Checking Contest's Philosophers P/T net
(places Think_i, Fork_i, Catch1_i, Catch2_i, Eat_i; transitions FF1a_i, FF1b_i,
FF2a_i, FF2b_i, End_i), whose reachability set has 3**n markings.
"""

from __future__ import annotations

from backend.petri.net import Arc, PetriNet, Place, Transition


def philosophers_arcs(
    n: int,
) -> tuple[list[str], dict[str, int], list[tuple[str, list[str], list[str]]]]:
    """Places, initial marking and (transition, inputs, outputs) of the n-philosopher net.

    Philosopher i sits between Fork_{i-1} (left) and Fork_i (right), indices mod n.
    """
    if n < 2:
        raise ValueError("the philosophers net needs n >= 2")
    places = [
        f"{kind}_{i}"
        for kind in ("Think", "Fork", "Catch1", "Catch2", "Eat")
        for i in range(1, n + 1)
    ]
    m0 = {f"Think_{i}": 1 for i in range(1, n + 1)} | {f"Fork_{i}": 1 for i in range(1, n + 1)}
    trans = []
    for i in range(1, n + 1):
        left, right = f"Fork_{(i - 2) % n + 1}", f"Fork_{i}"
        trans += [
            (f"FF1a_{i}", [f"Think_{i}", left], [f"Catch1_{i}"]),
            (f"FF1b_{i}", [f"Think_{i}", right], [f"Catch2_{i}"]),
            (f"FF2a_{i}", [f"Catch1_{i}", right], [f"Eat_{i}"]),
            (f"FF2b_{i}", [f"Catch2_{i}", left], [f"Eat_{i}"]),
            (f"End_{i}", [f"Eat_{i}"], [f"Think_{i}", left, right]),
        ]
    return places, m0, trans


def philosophers(n: int) -> PetriNet:
    places, m0, trans = philosophers_arcs(n)
    arcs = []
    for t, ins, outs in trans:
        arcs += [Arc(source=p, target=t) for p in ins]
        arcs += [Arc(source=t, target=p) for p in outs]
    return PetriNet(
        places=[Place(id=p, initial_tokens=m0.get(p, 0)) for p in places],
        transitions=[Transition(id=t) for t, _, _ in trans],
        arcs=arcs,
    )

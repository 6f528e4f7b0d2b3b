"""SNAKES (pip snakes==0.9.33): reachability graph of the philosophers net.

Uses ``snakes.nets.PetriNet`` with black tokens and ``StateGraph(net).build()``.
"""

from __future__ import annotations

import time

from netgen import philosophers_arcs


def reachability(n: int) -> tuple[int, int, float, float]:
    """Build the n-philosopher net in SNAKES and its state graph.

    Returns:
        (markings, edges, seconds spent in StateGraph.build).
    """
    from snakes.nets import PetriNet, Place, StateGraph, Transition, Value, dot

    places, m0, trans = philosophers_arcs(n)
    net = PetriNet(f"philosophers_{n}")
    for p in places:
        net.add_place(Place(p, [dot] * m0.get(p, 0)))
    for t, ins, outs in trans:
        net.add_transition(Transition(t))
        for p in ins:
            net.add_input(p, t, Value(dot))
        for p in outs:
            net.add_output(p, t, Value(dot))
    t0, c0 = time.perf_counter(), time.process_time()
    sg = StateGraph(net)
    sg.build()
    dt, cpu = time.perf_counter() - t0, time.process_time() - c0
    edges = sum(len(list(sg.successors(s))) for s in range(len(sg)))
    return len(sg), edges, dt, cpu

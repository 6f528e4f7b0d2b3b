"""pm4py (pip pm4py==2.7.23.11): reachability graph of the philosophers net.

Uses ``pm4py.objects.petri_net.utils.reachability_graph.construct_reachability_graph``
on a pm4py PetriNet built from the same arc lists as rtm's net.
"""

from __future__ import annotations

import contextlib
import io
import time

from netgen import philosophers_arcs


def reachability(n: int) -> tuple[int, int, float, float]:
    """Build the n-philosopher net in pm4py and its reachability graph.

    Returns:
        (markings, edges, seconds spent in construct_reachability_graph).
    """
    with contextlib.redirect_stdout(io.StringIO()):  # pm4py prints a banner on import
        from pm4py.objects.petri_net.obj import Marking, PetriNet
        from pm4py.objects.petri_net.utils import petri_utils
        from pm4py.objects.petri_net.utils.reachability_graph import (
            construct_reachability_graph,
        )

    places, m0, trans = philosophers_arcs(n)
    net = PetriNet(f"philosophers_{n}")
    pl = {}
    for p in places:
        pl[p] = PetriNet.Place(p)
        net.places.add(pl[p])
    for t, ins, outs in trans:
        tr = PetriNet.Transition(t, t)
        net.transitions.add(tr)
        for p in ins:
            petri_utils.add_arc_from_to(pl[p], tr, net)
        for p in outs:
            petri_utils.add_arc_from_to(tr, pl[p], net)
    im = Marking({pl[p]: k for p, k in m0.items()})
    t0, c0 = time.perf_counter(), time.process_time()
    ts = construct_reachability_graph(net, im)
    dt, cpu = time.perf_counter() - t0, time.process_time() - c0
    return len(ts.states), len(ts.transitions), dt, cpu

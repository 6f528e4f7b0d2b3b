"""Benchmark: reachability on a thin, deep state space, rtm against SNAKES.

Run from the repository root::

    python bench/bench_thin.py            # rtm up to 200,000 markings, SNAKES up to 5,000
    python bench/bench_thin.py --quick    # rtm up to 50,000, SNAKES up to 2,000

The net is WoPeD's MailboxUnbounded (../shared/reference/woped): 5 places,
4 transitions, one counter that grows without bound, so the breadth-first
search has a handful of new markings per level and as many levels as
markings. A search that touches every visited marking per level is
quadratic here; rtm's compiled search keeps its visited markings in a
hash table (backend/analysis/explore_compiled.py). Both tools stop after N
markings (rtm: ``max_states``; SNAKES: its lazily built ``StateGraph`` is
iterated N times). Printed: markings per second for each N, and the ratio
rtm/SNAKES at SNAKES' largest N.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

NET = ROOT / ".." / "shared" / "reference" / "woped" / "MailboxUnbounded.pnml"


def _compiled():
    from backend.petri.compiled import CompiledNet
    from backend.petri.io import load_net_file

    if not NET.exists():
        sys.exit(f"reference net missing: {NET.resolve()}")
    return CompiledNet.from_net(load_net_file(NET).net)


def rtm_rate(net, n: int) -> tuple[int, float]:
    from backend.analysis.reachability import explore

    t0 = time.perf_counter()
    ss = explore(net, max_states=n)
    return ss.n_states, time.perf_counter() - t0


def snakes_rate(net, n: int) -> tuple[int, float]:
    from snakes.nets import PetriNet, Place, StateGraph, Transition, Value, dot

    if int(net.pre.max()) > 1 or int(net.post.max()) > 1 or net.inhibit.any():
        sys.exit("the SNAKES peer here handles unit weights and no inhibitor arcs only")
    sn = PetriNet("thin")
    for i, p in enumerate(net.place_ids):
        sn.add_place(Place(p, [dot] * int(net.m0[i])))
    for j, t in enumerate(net.transition_ids):
        sn.add_transition(Transition(t))
        for i, p in enumerate(net.place_ids):
            if net.pre[i, j]:
                sn.add_input(p, t, Value(dot))
            if net.post[i, j]:
                sn.add_output(p, t, Value(dot))
    t0 = time.perf_counter()
    found = 0
    for _ in StateGraph(sn):
        found += 1
        if found >= n:
            break
    return found, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    net = _compiled()
    rtm_sizes = (5_000, 50_000) if args.quick else (5_000, 50_000, 200_000)
    peer_n = 2_000 if args.quick else 5_000
    print(f"MailboxUnbounded: {net.n_places} places, {net.n_transitions} transitions")
    rates = {}
    for n in sorted({*rtm_sizes, peer_n}):
        got, dt = rtm_rate(net, n)
        rates[n] = got / dt
        print(f"  rtm     {got:>8,} markings in {dt:8.3f} s  {got / dt:>12,.0f} markings/s")
    got, dt = snakes_rate(net, peer_n)
    peer = got / dt
    print(f"  SNAKES  {got:>8,} markings in {dt:8.3f} s  {peer:>12,.0f} markings/s")
    print(f"ratio rtm/SNAKES at {peer_n:,} markings: {rates[peer_n] / peer:,.0f}x")
    big = max(rtm_sizes)
    print(
        f"rtm rate at {big:,} vs {min(rtm_sizes):,} markings: "
        f"{rates[big] / rates[min(rtm_sizes)]:.2f} (1.0 = linear time)"
    )


if __name__ == "__main__":
    main()

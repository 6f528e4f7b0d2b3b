"""Benchmark: rtm's reachability graph + properties against pm4py and SNAKES.

Run from the repository root::

    python bench/bench_reachability.py            # full run (N up to 14, peers up to 60 s, MCC)
    python bench/bench_reachability.py --quick    # N up to 12, peers up to 10 s, no MCC

Every measurement runs in a fresh child process (so peak RSS is that run's
own) under a wall-clock timeout. The net is the MCC Philosophers net
(bench/netgen.py, 3**N markings). The same net is built in each peer's own
data model (bench/peers/); the states each tool reports are checked against
3**N. Printed: markings per second of the graph construction (rtm: explore;
pm4py: construct_reachability_graph; SNAKES: StateGraph.build), the time of
rtm's properties (bounds, deadlocks, liveness levels, reversibility), peak
RSS, and the ratio rtm/peer at the largest N each peer finishes in time.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
MCC = ROOT / ".." / "shared" / "reference" / "mcc"
MCC_LARGEST = ["FMS-PT-00005", "CircadianClock-PT-000010", "Kanban-PT-00005", "TokenRing-PT-010"]


def _peak_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _rtm_props(ss) -> None:
    from backend.analysis.properties import (
        dead_states,
        liveness_levels,
        place_bounds,
        reversibility,
    )

    place_bounds(ss)
    dead_states(ss)
    if ss.complete:
        liveness_levels(ss)
        reversibility(ss)


def child_rtm(n: int, repeats: int) -> dict:
    from netgen import philosophers

    from backend.analysis.reachability import explore
    from backend.petri.compiled import CompiledNet

    cn = CompiledNet.from_net(philosophers(n))
    best = None
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        ss = explore(cn)
        t1, c1 = time.perf_counter(), time.process_time()
        _rtm_props(ss)
        c2, t2 = time.process_time(), time.perf_counter()
        run = {
            "states": ss.n_states,
            "edges": ss.n_edges,
            "explore_s": t1 - t0,
            "explore_cpu_s": c1 - c0,
            "props_s": t2 - t1,
            "cpu_s": c2 - c0,
        }
        if best is None or run["explore_s"] + run["props_s"] < best["explore_s"] + best["props_s"]:
            best = run
        del ss
    return {**best, "peak_mib": _peak_mib()}


def child_peer(peer: str, n: int) -> dict:
    if peer == "pm4py":
        from peers.pm4py_peer import reachability
    else:
        from peers.snakes_peer import reachability
    states, edges, dt, cpu = reachability(n)
    return {
        "states": states,
        "edges": edges,
        "explore_s": dt,
        "explore_cpu_s": cpu,
        "peak_mib": _peak_mib(),
    }


def child_mcc(name: str) -> dict:
    from backend.analysis.reachability import explore
    from backend.petri.compiled import CompiledNet
    from backend.petri.io import load_net_file

    cn = CompiledNet.from_net(load_net_file(MCC / f"{name}.pnml").net)
    t0 = time.perf_counter()
    ss = explore(cn)
    t1 = time.perf_counter()
    _rtm_props(ss)
    t2 = time.perf_counter()
    return {
        "states": ss.n_states,
        "edges": ss.n_edges,
        "complete": ss.complete,
        "explore_s": t1 - t0,
        "props_s": t2 - t1,
        "peak_mib": _peak_mib(),
    }


def run_child(args: list[str], timeout: float) -> dict | None:
    """Run this script in child mode; None when it times out or fails."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE), str(ROOT)])}
    try:
        out = subprocess.run(
            [sys.executable, str(Path(__file__).resolve()), "--child", *args],
            capture_output=True,
            text=True,
            timeout=timeout,
            env=env,
            cwd=ROOT,
        )
    except subprocess.TimeoutExpired:
        return None
    if out.returncode != 0:
        print(f"  child {args} failed:\n{out.stderr[-2000:]}", file=sys.stderr)
        return None
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes, 10 s peer limit, no MCC")
    ap.add_argument("--peer-timeout", type=float, default=None, help="seconds per peer run")
    ap.add_argument("--no-peers", action="store_true")
    ap.add_argument("--no-mcc", action="store_true")
    ap.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    a = ap.parse_args()

    if a.child:
        kind = a.child[0]
        if kind == "rtm":
            res = child_rtm(int(a.child[1]), int(a.child[2]))
        elif kind == "mcc":
            res = child_mcc(a.child[1])
        else:
            res = child_peer(kind, int(a.child[1]))
        print(json.dumps(res))
        return 0

    sizes = [6, 8, 10, 12] if a.quick else [6, 8, 10, 12, 13, 14]
    peer_timeout = a.peer_timeout or (10.0 if a.quick else 60.0)
    print(f"# reachability benchmark, {time.strftime('%Y-%m-%d %H:%M')}, {os.cpu_count()} cores")
    print("## rtm: philosophers N (explore + properties, single process)")
    print("(wall-clock seconds; 'cpu s' = process CPU time of explore + properties)")
    print(
        f"{'N':>3} {'markings':>10} {'edges':>11} {'explore s':>10} {'props s':>8} "
        f"{'total s':>8} {'cpu s':>7} {'markings/s':>12} {'peak MiB':>9}"
    )
    rtm: dict[int, dict] = {}
    for n in sizes:
        r = run_child(["rtm", str(n), "3" if n <= 12 else "1"], timeout=600)
        if r is None:
            print(f"{n:>3} failed or timed out")
            continue
        assert r["states"] == 3**n, f"rtm found {r['states']} markings for N={n}, expected 3**N"
        rtm[n] = r
        tot = r["explore_s"] + r["props_s"]
        print(
            f"{n:>3} {r['states']:>10} {r['edges']:>11} {r['explore_s']:>10.3f} "
            f"{r['props_s']:>8.3f} {tot:>8.3f} {r['cpu_s']:>7.3f} {r['states'] / r['explore_s']:>12.0f} "
            f"{r['peak_mib']:>9.0f}",
            flush=True,
        )

    if not a.no_peers:
        for peer in ("pm4py", "snakes"):
            print(f"## {peer}: philosophers N, graph construction only, limit {peer_timeout:.0f} s")
            last = None
            for n in range(2, 15):
                t0 = time.perf_counter()
                r = run_child([peer, str(n)], timeout=peer_timeout)
                if r is None:
                    print(
                        f"{n:>3} did not finish within {peer_timeout:.0f} s "
                        f"(wall {time.perf_counter() - t0:.0f} s)"
                    )
                    break
                assert r["states"] == 3**n, f"{peer} found {r['states']} markings for N={n}"
                last = (n, r)
                print(
                    f"{n:>3} {r['states']:>10} {r['edges']:>11} {r['explore_s']:>10.3f} s "
                    f"{r['states'] / max(r['explore_s'], 1e-9):>12.0f} markings/s, "
                    f"CPU {r['explore_cpu_s']:.3f} s",
                    flush=True,
                )
            if last is None:
                continue
            n, r = last
            mine = rtm.get(n) or run_child(["rtm", str(n), "3"], timeout=600)
            ours = mine["states"] / mine["explore_s"]
            theirs = r["states"] / r["explore_s"]
            # CPU time as well: on a shared machine the wall clock of a short
            # run is mostly the time other processes held the cores.
            cpu_ratio = r["explore_cpu_s"] / max(mine["explore_cpu_s"], 1e-9)
            print(
                f"ratio rtm/{peer} at N={n}: {ours:.0f} / {theirs:.0f} markings/s "
                f"= {ours / theirs:.0f}x wall; CPU {mine['explore_cpu_s']:.4f} s / "
                f"{r['explore_cpu_s']:.3f} s = {cpu_ratio:.0f}x",
                flush=True,
            )

    if not (a.quick or a.no_mcc):
        print("## rtm on the largest MCC reference nets (explore + properties)")
        if not MCC.is_dir():
            print(f"MCC folder missing: {MCC}")
            return 1
        for name in MCC_LARGEST:
            r = run_child(["mcc", name], timeout=600)
            if r is None:
                print(f"{name:32s} failed or timed out")
                continue
            print(
                f"{name:32s} {r['states']:>10} {r['edges']:>11} explore {r['explore_s']:7.2f} s "
                f"props {r['props_s']:7.2f} s peak {r['peak_mib']:6.0f} MiB",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Benchmark: the compiled Karp-Miller construction against the Python one.

Run from the repository root::

    python bench/bench_coverability.py           # three unbounded nets, 115,000-390,000 nodes
    python bench/bench_coverability.py --quick   # the smallest of them

Both constructions build the coverability tree (Cassandras and Lafortune
1999, sec. 4.4) of the same net in the same process, one after the other,
and the trees are checked equal node for node. Printed per net: the tree's
nodes and distinct markings; wall and CPU time of ``coverability_tree``
through the C kernel (``_cover.c``) and through the Python loop, and their
ratio; the kernel alone (the rest is building the Python node objects,
which both share); the bytes holding the markings (sparse rows against the
Python loop's dense int64 rows). The nets:

* ``sources(14)``: 14 source transitions, each feeding its own place; the
  tree has 1 + 14 * 2**14 nodes (one distinct marking per set of omega
  places), checked;
* ``philosophers(N)`` plus a transition that adds forks (unbounded): the
  MCC Philosophers net with an extra source of Fork_1 tokens.

The machine is shared: the load average is printed before and after, and
CPU time beside wall time.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent)]

from netgen import philosophers  # noqa: E402

from backend.analysis import cover_native, coverability  # noqa: E402
from backend.petri.compiled import CompiledNet  # noqa: E402
from backend.petri.net import Arc, PetriNet, Place, Transition  # noqa: E402


def sources(k: int) -> PetriNet:
    """k source transitions t_i, each feeding its own place p_i."""
    return PetriNet(
        places=[Place(id=f"p{i}") for i in range(k)],
        transitions=[Transition(id=f"t{i}") for i in range(k)],
        arcs=[Arc(source=f"t{i}", target=f"p{i}") for i in range(k)],
    )


def philosophers_with_forks(n: int) -> PetriNet:
    """The n-philosopher net plus a transition that puts a fork on Fork_1."""
    net = philosophers(n)
    return PetriNet(
        places=net.places,
        transitions=[*net.transitions, Transition(id="new_fork")],
        arcs=[*net.arcs, Arc(source="new_fork", target="Fork_1")],
    )


def timed(run: Callable[[], object]) -> tuple[object, float, float]:
    wall, cpu = time.perf_counter(), time.process_time()
    out = run()
    return out, time.perf_counter() - wall, time.process_time() - cpu


def measure(name: str, net: PetriNet, expected_nodes: int | None) -> None:
    cn = CompiledNet.from_net(net)
    limit = 2_000_000
    arrays, k_wall, k_cpu = timed(lambda: cover_native.coverability_arrays(cn, limit))
    c_tree, c_wall, c_cpu = timed(lambda: coverability._compiled_tree(cn, limit, None))
    p_tree, p_wall, p_cpu = timed(lambda: coverability.python_coverability_tree(cn, limit))
    assert c_tree == p_tree, f"{name}: the trees differ"
    assert c_tree.complete and not c_tree.bounded
    nodes = len(c_tree.nodes)
    if expected_nodes is not None:
        assert nodes == expected_nodes, (name, nodes, expected_nodes)
    sparse = arrays.places.nbytes + arrays.values.nbytes + arrays.row_ptr.nbytes
    dense = nodes * cn.n_places * 8
    lines = [
        f"{name:24s} {cn.n_places:4d} places  {nodes:8,d} nodes  "
        f"{arrays.row_first.size:7,d} distinct",
        f"  compiled  {c_wall:7.3f} s wall  {c_cpu:7.3f} s CPU   "
        f"(kernel {k_wall:.3f} s wall, {k_cpu:.3f} s CPU)",
        f"  python    {p_wall:7.3f} s wall  {p_cpu:7.3f} s CPU",
        f"  ratio python/compiled  {p_wall / c_wall:5.1f}x wall  {p_cpu / c_cpu:5.1f}x CPU   "
        f"python/kernel {p_cpu / max(k_cpu, 1e-9):6.1f}x CPU",
        f"  markings: {sparse / 2**20:7.2f} MiB sparse rows against {dense / 2**20:8.2f} MiB dense",
    ]
    print("\n".join(lines), flush=True)


def main() -> None:
    quick = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    quick.add_argument("--quick", action="store_true", help="only the smallest net")
    args = quick.parse_args()
    if cover_native.library() is None:
        sys.exit("the C library backend/analysis/_cover*.so is not built (pip install -e .)")
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    measure("philosophers(8)+forks", philosophers_with_forks(8), None)
    if not args.quick:
        measure("sources(14)", sources(14), 1 + 14 * 2**14)
        measure("philosophers(9)+forks", philosophers_with_forks(9), None)
    print(f"load average after:  {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()

"""Arcs of the small loop nets the service and executor benchmarks build.

``bench_service.py`` (paced loops, independent cycles) and
``bench_executor.py`` (a ring of tasks) each join places and transitions in
a closed path; :func:`path_arcs` writes that path once.
"""

from __future__ import annotations

from itertools import pairwise


def path_arcs(*nodes: str) -> list[dict[str, str]]:
    """The arcs ``nodes[0] -> nodes[1] -> ... -> nodes[-1]`` of a net
    document (a cycle when the last node is the first)."""
    return [{"source": a, "target": b} for a, b in pairwise(nodes)]

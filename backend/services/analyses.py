"""The analyses the service offers, as plain functions of a net document.

Each returns JSON-ready data. They run inside job processes
(:mod:`backend.services.jobs`), never in the web server's process, so a long
analysis cannot hold the server's interpreter.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from backend.petri.compiled import CompiledNet
from backend.petri.document import NetDocument, document_from_dict
from backend.petri.errors import NetError
from backend.petri.marking import OMEGA

Progress = Callable[[str, int], None]


def qualitative(doc: NetDocument, params: dict[str, Any], progress: Progress) -> dict[str, Any]:
    from backend.analysis.report import DEFAULT_MAX_STATES, qualitative_report

    max_states = int(params.get("max_states", DEFAULT_MAX_STATES))
    if max_states < 1:
        raise NetError("params.max_states", "must be at least 1")
    return qualitative_report(doc, max_states=max_states, progress=progress).figures


def coverability(doc: NetDocument, params: dict[str, Any], progress: Progress) -> dict[str, Any]:
    """The coverability tree as a graph the editor can draw."""
    from backend.analysis.coverability import coverability_tree

    max_nodes = int(params.get("max_nodes", 20_000))
    if max_nodes < 1:
        raise NetError("params.max_nodes", "must be at least 1")
    progress("coverability", 0)
    tree = coverability_tree(CompiledNet.from_net(doc.net), max_nodes=max_nodes)
    nodes = [
        {
            "id": n.id,
            "marking": {p: ("omega" if v is OMEGA else v) for p, v in n.marking.items()},
            "kind": n.kind.value,
            "parent": n.parent,
            "via": n.via,
            "depth": n.depth,
            "duplicate_of": n.duplicate_of,
        }
        for n in tree.nodes
    ]
    edges = [
        {"source": i, "transition": t, "target": child}
        for i, kids in enumerate(tree.children)
        for t, child in kids
    ]
    return {
        "nodes": nodes,
        "edges": edges,
        "omega_places": list(tree.omega_places),
        "bounded": tree.bounded,
        "complete": tree.complete,
        "approximate": tree.approximate,
        "notes": list(tree.notes),
    }


ANALYSES: dict[str, Callable[[NetDocument, dict[str, Any], Progress], dict[str, Any]]] = {
    "qualitative": qualitative,
    "coverability": coverability,
}


def run_analysis(
    kind: str, document: dict[str, Any], params: dict[str, Any], progress: Progress
) -> dict[str, Any]:
    if kind not in ANALYSES:
        raise NetError(
            "kind", f"unknown analysis {kind!r}; choose one of {', '.join(sorted(ANALYSES))}"
        )
    return ANALYSES[kind](document_from_dict(document), params, progress)

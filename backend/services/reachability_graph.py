"""The reachability graph of a stored net (its current revision), for the
editor's graph view and its export (DOT, GraphML)."""

from __future__ import annotations

from backend.analysis.reachability_graph import (
    ReachabilityGraph,
    reachability_graph,
    to_dot,
    to_graphml,
)
from backend.petri.document import document_from_dict
from backend.services.nets import NetService

__all__ = ["ReachabilityGraph", "stored_net_graph", "to_dot", "to_graphml"]


def stored_net_graph(nets: NetService, net_id: str, max_states: int) -> ReachabilityGraph:
    """The graph of ``net_id``'s saved revision, cut at ``max_states`` markings."""
    doc = document_from_dict(nets.get(net_id).document)
    return reachability_graph(doc, max_states=max_states)

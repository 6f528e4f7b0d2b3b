"""The reachability graph of a net as JSON (the editor's graph view), DOT
(Graphviz) or GraphML (yEd, Gephi)."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Query
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response

from backend.api.deps import ServicesDep
from backend.services.reachability_graph import (
    ReachabilityGraph,
    stored_net_graph,
    to_dot,
    to_graphml,
)

router = APIRouter(prefix="/api", tags=["analysis"])

MEDIA = {"dot": "text/vnd.graphviz", "graphml": "application/graphml+xml"}
MAX_STATES = 1_000_000


@router.get(
    "/nets/{net_id}/reachability-graph",
    response_model=ReachabilityGraph,
    responses={
        200: {
            "content": {MEDIA["dot"]: {}, MEDIA["graphml"]: {}},
            "description": "the graph as JSON, or as DOT / GraphML text with format=dot|graphml",
        }
    },
)
async def reachability_graph(
    net_id: str,
    services: ServicesDep,
    format: Annotated[
        Literal["json", "dot", "graphml"], Query(description="json, dot (Graphviz) or graphml")
    ] = "json",
    max_states: Annotated[
        int, Query(ge=1, le=MAX_STATES, description="stop after this many markings")
    ] = 500,
) -> ReachabilityGraph | Response:
    """The reachable markings of the net's saved revision and the firings between them,
    m0, dead and home markings and terminal strongly connected components marked."""
    graph = await run_in_threadpool(stored_net_graph, services.nets, net_id, max_states)
    if format == "json":
        return graph
    text = to_dot(graph) if format == "dot" else to_graphml(graph)
    name = f"{net_id}.{'dot' if format == 'dot' else 'graphml'}"
    return Response(
        text,
        media_type=MEDIA[format],
        headers={"Content-Disposition": f'attachment; filename="{name}"'},
    )

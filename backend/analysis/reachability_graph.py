"""The reachability graph as a document: its markings and firings with the
marks a reader looks for, and its export to Graphviz DOT and GraphML.

Nodes are the reachable markings (Murata 1989, sec. IV-A), numbered in BFS
order from m0 (node 0), so each node's ``parent``/``via`` pair is the last
step of a shortest firing sequence from m0. Marked are the dead markings
(no transition enabled), the home markings (reachable from every reachable
marking) and the terminal strongly connected components (no edge leaves
them: where every run ends up; Murata, sec. V). Edges carry the transition
fired, by id and by name. A graph cut at ``max_states`` is ``complete:
false``: its dead markings are still true deadlocks (only fully expanded
states count), while home markings and terminal components are unknown
(null) since they depend on the whole graph.

>>> from backend.petri.document import document_from_dict
>>> doc = document_from_dict({"net": {
...     "places": [{"id": "a", "initial_tokens": 1}, {"id": "b"}],
...     "transitions": [{"id": "go", "name": "Go"}],
...     "arcs": [{"source": "a", "target": "go"}, {"source": "go", "target": "b"}]}})
>>> g = reachability_graph(doc, max_states=10)
>>> [(e.source, e.target, e.name) for e in g.edges]
[(0, 1, 'Go')]
>>> [n.dead for n in g.nodes], g.nodes[1].home, g.nodes[1].terminal_scc
([False, True], True, 0)
"""

from __future__ import annotations

from xml.sax.saxutils import escape, quoteattr

import numpy as np
import scipy.sparse
from pydantic import BaseModel, Field
from scipy.sparse.csgraph import connected_components

from backend.analysis.reachability import explore
from backend.petri.compiled import CompiledNet
from backend.petri.document import NetDocument

__all__ = [
    "GraphEdge",
    "GraphNode",
    "ReachabilityGraph",
    "reachability_graph",
    "to_dot",
    "to_graphml",
]

COUNT_LIMIT = 200_000
"""A cut graph says how many markings the net has, counted up to this many."""


class GraphNode(BaseModel):
    id: int = Field(description="BFS number; 0 is the initial marking")
    marking: dict[str, int] = Field(
        description="tokens of the marked places (unmarked ones left out)"
    )
    initial: bool
    dead: bool = Field(description="no transition is enabled (only fully expanded nodes)")
    home: bool | None = Field(
        description="reachable from every reachable marking; null on a cut graph"
    )
    terminal_scc: int | None = Field(
        description="number of the terminal strongly connected component it is in, else null"
    )
    depth: int = Field(description="firings on a shortest sequence from m0")
    parent: int | None = Field(description="previous node on a shortest sequence from m0")
    via: str | None = Field(description="transition fired from the parent")


class GraphEdge(BaseModel):
    source: int
    target: int
    transition: str
    name: str = Field(description="the transition's name (its id when it has none)")


class ReachabilityGraph(BaseModel):
    name: str
    complete: bool = Field(description="false when max_states cut the search")
    max_states: int
    n_states: int
    n_edges: int
    total_states: int | None = Field(
        description="markings of the whole graph when it was cut and counted (up to COUNT_LIMIT)"
    )
    total_states_at_least: int | None = Field(
        description="a lower bound when even the count stopped at COUNT_LIMIT"
    )
    terminal_sccs: int | None
    places: dict[str, str] = Field(description="place id -> name, for labels")
    transitions: dict[str, str] = Field(description="transition id -> name")
    nodes: list[GraphNode]
    edges: list[GraphEdge]


def _terminal_components(n: int, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Per state the number of its terminal SCC (bottom component), -1 if none."""
    g = scipy.sparse.csr_array((np.ones(src.shape[0]), (src, dst)), shape=(n, n))
    g.sum_duplicates()
    k, label = connected_components(g, directed=True, connection="strong")
    bottom = np.ones(k, dtype=bool)
    leaving = label[src] != label[dst]
    bottom[label[src[leaving]]] = False
    numbers = np.full(k, -1, dtype=np.int64)
    # Numbered in the order of their first (lowest BFS) state, so m0's side comes first.
    firsts = sorted((int(np.flatnonzero(label == c)[0]), c) for c in np.flatnonzero(bottom))
    for i, (_, c) in enumerate(firsts):
        numbers[c] = i
    return numbers[label]


def reachability_graph(doc: NetDocument, max_states: int = 500) -> ReachabilityGraph:
    """The reachability graph of ``doc``'s net up to ``max_states`` markings."""
    net = CompiledNet.from_net(doc.net)
    ss = explore(net, max_states=max_states)
    names = {t.id: t.name or t.id for t in doc.net.transitions}
    places = {p.id: p.name or p.id for p in doc.net.places}
    n = ss.n_states
    src, dst = np.asarray(ss.src, dtype=np.int64), np.asarray(ss.dst, dtype=np.int64)
    tids = [net.transition_ids[int(t)] for t in ss.transition]
    out_deg = np.bincount(src, minlength=n)
    expanded = ss.expanded
    terminal = _terminal_components(n, src, dst) if ss.complete else None
    n_terminal = None if terminal is None else int(terminal.max() + 1) if n else 0
    # Home markings: exactly the states of the one terminal component, when there is one.
    home = None if terminal is None else (terminal == 0) & (n_terminal == 1)
    parent_edge = ss.parent_edge if ss.parent_edge is not None else np.full(n, -1)
    depth = np.zeros(n, dtype=np.int64)
    for i in range(1, n):  # BFS order: a parent comes before its children
        e = int(parent_edge[i])
        depth[i] = depth[int(src[e])] + 1 if e >= 0 else 0
    # Each node's marked places only: a dense row per state would cost
    # states x places (a ring of 100,000 places: 10^10 counts).
    at, place, count = ss.marked_places(np.arange(n))
    starts = np.searchsorted(at, np.arange(n + 1)).tolist()
    place_ids, place, count = net.place_ids, place.tolist(), count.tolist()
    nodes = []
    for i in range(n):
        e = int(parent_edge[i])
        span = range(starts[i], starts[i + 1])
        nodes.append(
            GraphNode(
                id=i,
                marking={place_ids[place[a]]: count[a] for a in span},
                initial=i == 0,
                dead=bool(i < expanded and out_deg[i] == 0),
                home=None if home is None else bool(home[i]),
                terminal_scc=None if terminal is None or terminal[i] < 0 else int(terminal[i]),
                depth=int(depth[i]),
                parent=int(src[e]) if e >= 0 else None,
                via=tids[e] if e >= 0 else None,
            )
        )
    edges = [
        GraphEdge(source=int(s), target=int(d), transition=t, name=names[t])
        for s, d, t in zip(src, dst, tids, strict=True)
    ]
    total, at_least = None, None
    if not ss.complete:
        counted = explore(net, max_states=COUNT_LIMIT)
        if counted.complete:
            total = counted.n_states
        else:
            at_least = counted.n_states
    return ReachabilityGraph(
        name=doc.name,
        complete=ss.complete,
        max_states=max_states,
        n_states=n,
        n_edges=len(edges),
        total_states=total,
        total_states_at_least=at_least,
        terminal_sccs=n_terminal,
        places=places,
        transitions=names,
        nodes=nodes,
        edges=edges,
    )


def _marking_label(g: ReachabilityGraph, node: GraphNode) -> str:
    parts = [
        f"{g.places.get(p, p)}:{k}" if k != 1 else g.places.get(p, p)
        for p, k in node.marking.items()
    ]
    return f"M{node.id}: " + (" ".join(parts) if parts else "(empty)")


def _dot_id(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def to_dot(g: ReachabilityGraph) -> str:
    """Graphviz DOT: m0 bold, dead markings red octagons, home markings double circles."""
    lines = [
        f"digraph {_dot_id(g.name or 'reachability graph')} {{",
        "  rankdir=TB;",
        "  node [shape=ellipse];",
    ]
    if not g.complete:
        lines.append(f"  label={_dot_id(f'cut at {g.n_states} markings')};")
    for n in g.nodes:
        attrs = [f"label={_dot_id(_marking_label(g, n))}"]
        if n.initial:
            attrs.append("style=bold")
        if n.dead:
            attrs += ["shape=octagon", "color=red"]
        elif n.home:
            attrs.append("shape=doublecircle")
        if n.terminal_scc is not None:
            attrs.append(f"tooltip={_dot_id(f'terminal SCC {n.terminal_scc}')}")
        lines.append(f"  m{n.id} [{', '.join(attrs)}];")
    for e in g.edges:
        lines.append(f"  m{e.source} -> m{e.target} [label={_dot_id(e.name)}];")
    lines.append("}")
    return "\n".join(lines) + "\n"


def to_graphml(g: ReachabilityGraph) -> str:
    """GraphML (yEd, Gephi, networkx): node data marking, initial, dead, home, terminal SCC; edge data transition."""
    keys = [
        ("label", "node", "string"),
        ("marking", "node", "string"),
        ("initial", "node", "boolean"),
        ("dead", "node", "boolean"),
        ("home", "node", "boolean"),
        ("terminal_scc", "node", "int"),
        ("transition", "edge", "string"),
        ("name", "edge", "string"),
    ]
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<graphml xmlns="http://graphml.graphdrawing.org/xmlns" '
        'xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" '
        'xsi:schemaLocation="http://graphml.graphdrawing.org/xmlns '
        'http://graphml.graphdrawing.org/xmlns/1.0/graphml.xsd">',
    ]
    for k, domain, typ in keys:
        out.append(f'  <key id="{k}" for="{domain}" attr.name="{k}" attr.type="{typ}"/>')
    out.append(f'  <graph id={quoteattr(g.name or "reachability graph")} edgedefault="directed">')
    b = lambda v: "true" if v else "false"  # noqa: E731
    for n in g.nodes:
        data = {
            "label": _marking_label(g, n),
            "marking": " ".join(f"{p}:{k}" for p, k in n.marking.items()),
            "initial": b(n.initial),
            "dead": b(n.dead),
        }
        if n.home is not None:
            data["home"] = b(n.home)
        if n.terminal_scc is not None:
            data["terminal_scc"] = str(n.terminal_scc)
        cells = "".join(f'<data key="{k}">{escape(v)}</data>' for k, v in data.items())
        out.append(f'    <node id="m{n.id}">{cells}</node>')
    for i, e in enumerate(g.edges):
        out.append(
            f'    <edge id="e{i}" source="m{e.source}" target="m{e.target}">'
            f'<data key="transition">{escape(e.transition)}</data>'
            f'<data key="name">{escape(e.name)}</data></edge>'
        )
    out += ["  </graph>", "</graphml>"]
    return "\n".join(out) + "\n"

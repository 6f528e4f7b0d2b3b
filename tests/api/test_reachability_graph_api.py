"""GET /api/nets/{id}/reachability-graph: the graph of the saved revision
against closed forms (two independent two-state cycles: 4 markings, 8
firings, one terminal component that is all home markings; a line: one
dead marking), the count checked against the qualitative report (an
independent method), the cut at max_states with the total counted, DOT and
GraphML exports, and bad input as 4xx naming the parameter."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import httpx
import pytest

from tests.conftest import net_doc, post_net

pytestmark = pytest.mark.anyio

TWO_CYCLES = net_doc(
    "a1>ta>a2>ua>a1 b1>tb>b2>ub>b1",
    name="two cycles",
    marking={"a1": 1, "b1": 1},
    places="a1 a2 b1 b2",
    names={"a1": "A idle", "a2": "A busy", "ta": "start A", "ua": "stop A"},
)

LINE = net_doc("p1>t>p2", name="line", marking={"p1": 2}, names={"t": "move"})


async def test_two_independent_cycles_closed_form(client: httpx.AsyncClient) -> None:
    net = await post_net(client, TWO_CYCLES)
    g = (await client.get(f"/api/nets/{net}/reachability-graph")).json()
    assert (g["n_states"], g["n_edges"], g["complete"]) == (4, 8, True)
    assert g["terminal_sccs"] == 1
    assert all(n["home"] and n["terminal_scc"] == 0 and not n["dead"] for n in g["nodes"])
    assert g["nodes"][0]["initial"] and g["nodes"][0]["marking"] == {"a1": 1, "b1": 1}
    # Edges by name; BFS depth is the number of busy machines.
    assert {e["name"] for e in g["edges"]} == {"start A", "stop A", "tb", "ub"}
    for n in g["nodes"]:
        assert n["depth"] == ("a2" in n["marking"]) + ("b2" in n["marking"])
        if n["parent"] is not None:  # a shortest sequence: parent one step closer to m0
            assert g["nodes"][n["parent"]]["depth"] == n["depth"] - 1
            assert any(
                e["source"] == n["parent"]
                and e["target"] == n["id"]
                and e["transition"] == n["via"]
                for e in g["edges"]
            )


async def test_a_line_ends_in_its_dead_marking(client: httpx.AsyncClient) -> None:
    net = await post_net(client, LINE)
    g = (await client.get(f"/api/nets/{net}/reachability-graph")).json()
    assert [n["marking"] for n in g["nodes"]] == [{"p1": 2}, {"p1": 1, "p2": 1}, {"p2": 2}]
    assert [n["dead"] for n in g["nodes"]] == [False, False, True]
    assert [n["home"] for n in g["nodes"]] == [False, False, True]
    assert [n["terminal_scc"] for n in g["nodes"]] == [None, None, 0]


async def test_cut_graph_counts_the_markings_and_exports(client: httpx.AsyncClient) -> None:
    net = await post_net(client, TWO_CYCLES)
    g = (await client.get(f"/api/nets/{net}/reachability-graph?max_states=2")).json()
    assert (g["complete"], g["n_states"], g["total_states"]) == (False, 2, 4)
    assert g["terminal_sccs"] is None and all(n["home"] is None for n in g["nodes"])
    # The qualitative report, an independent count, agrees on the whole graph.
    rep = (await client.post(f"/api/nets/{net}/analysis/qualitative")).json()
    assert rep["reachable_markings"] == 4
    dot = await client.get(f"/api/nets/{net}/reachability-graph?format=dot")
    assert dot.headers["content-type"].startswith("text/vnd.graphviz")
    assert dot.text.startswith('digraph "two cycles" {') and dot.text.count(" -> ") == 8
    assert '[label="start A"]' in dot.text and "A idle" in dot.text
    gml = await client.get(f"/api/nets/{net}/reachability-graph?format=graphml")
    assert gml.headers["content-type"].startswith("application/graphml+xml")
    ns = {"g": "http://graphml.graphdrawing.org/xmlns"}
    root = ET.fromstring(gml.text)
    assert len(root.findall(".//g:node", ns)) == 4
    edges = root.findall(".//g:edge", ns)
    assert len(edges) == 8
    assert {e.find("g:data[@key='name']", ns).text for e in edges} == {
        "start A",
        "stop A",
        "tb",
        "ub",
    }


@pytest.mark.parametrize(
    ("query", "element"),
    [("format=xml", "format"), ("max_states=0", "max_states"), ("max_states=x", "max_states")],
)
async def test_bad_parameters_are_422_naming_them(
    client: httpx.AsyncClient, query: str, element: str
) -> None:
    net = await post_net(client, LINE)
    r = await client.get(f"/api/nets/{net}/reachability-graph?{query}")
    assert r.status_code == 422, r.text
    assert element in r.json()["error"]["element"]


async def test_unknown_net_is_404(client: httpx.AsyncClient) -> None:
    r = await client.get("/api/nets/nope/reachability-graph")
    assert r.status_code == 404
    assert "nope" in r.text

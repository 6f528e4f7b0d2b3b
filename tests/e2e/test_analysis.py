"""Analyses run from the editor: a job with progress, the qualitative report
with its witnesses replayed on the canvas, the coverability tree with a
click showing a node's marking and the omega places marked."""

from __future__ import annotations

import pytest

from tests.e2e.conftest import node, open_editor


def make_net(service, name, places, transitions, arcs, conditions=None, events=()):
    doc = {
        "format": "rtm-net",
        "version": 1,
        "name": name,
        "net": {
            "places": [{"id": p, "initial_tokens": m} for p, m in places],
            "transitions": [{"id": t} for t in transitions],
            "arcs": [{"source": s, "target": t, "weight": w} for s, t, w in arcs],
        },
        "interpretation": {"events": list(events), "conditions": conditions or {}},
        "layout": {
            "nodes": {
                n: {"x": 80 + 110 * i, "y": 120 + 60 * (i % 2)}
                for i, n in enumerate([p for p, _ in places] + list(transitions))
            }
        },
    }
    return service.api("POST", "/api/nets", doc)["id"]


def run_analysis(page, kind):
    page.get_by_test_id("analysis-kind").select_option(kind)
    page.get_by_test_id("btn-analyze").click()
    page.wait_for_selector(
        f'[data-testid="analysis-progress"]:has-text("{kind}: done")', timeout=60_000
    )


def test_qualitative_report_replays_the_deadlock_trace(page, service):
    net = make_net(
        service,
        "line",
        [("p1", 1), ("p2", 0), ("p3", 0)],
        ["t1", "t2"],
        [("p1", "t1", 1), ("t1", "p2", 1), ("p2", "t2", 1), ("t2", "p3", 1)],
    )
    expected = service.api("POST", f"/api/nets/{net}/analysis/qualitative")
    assert expected["deadlock_trace"] == ["t1", "t2"]
    open_editor(page, service, f"#net={net}")
    page.wait_for_selector('[data-testid="canvas"] [data-id="p3"]')
    run_analysis(page, "qualitative")
    figures = page.get_by_test_id("qualitative-figures")
    assert figures.locator('[data-figure="deadlock markings"] td').inner_text() == str(
        expected["deadlock_markings"]
    )
    assert figures.locator('[data-figure="reachable markings"] td').inner_text() == "3"
    tokens = lambda: [node(page, p).get_attribute("data-tokens") for p in ("p1", "p2", "p3")]  # noqa: E731
    page.get_by_test_id("witness-deadlock-replay").click()
    assert tokens() == ["1", "0", "0"]
    page.get_by_test_id("witness-deadlock-next").click()
    assert tokens() == ["0", "1", "0"]
    assert "highlight" in node(page, "t1").get_attribute("class")
    page.get_by_test_id("witness-deadlock-next").click()
    assert tokens() == ["0", "0", "1"]
    assert "step 2 / 2" in page.get_by_test_id("witness-deadlock-step").inner_text()


def test_non_exclusive_conflict_is_highlighted_with_its_events(page, service):
    net = make_net(
        service,
        "choice",
        [("p", 1), ("q", 0), ("r", 0)],
        ["ta", "tb"],
        [("p", "ta", 1), ("p", "tb", 1), ("ta", "q", 1), ("tb", "r", 1)],
        conditions={"ta": "a", "tb": "b or not a"},
        events=["a", "b"],
    )
    open_editor(page, service, f"#net={net}")
    page.wait_for_selector('[data-testid="canvas"] [data-id="tb"]')
    run_analysis(page, "qualitative")
    item = page.locator('[data-testid="conflict-list"] li[data-place="p"]')
    assert "not exclusive" in item.inner_text()
    assert "a=true" in item.inner_text() and "b=true" in item.inner_text()
    item.click()
    for t in ("p", "ta", "tb"):
        assert "conflict" in node(page, t).get_attribute("class")


def test_coverability_tree_click_shows_the_marking_with_omega(page, service):
    # t keeps its token in p0 and adds one to p1: p1 is unbounded.
    net = make_net(
        service,
        "pump",
        [("p0", 1), ("p1", 0)],
        ["t"],
        [("p0", "t", 1), ("t", "p0", 1), ("t", "p1", 1)],
    )
    tree = service.api("GET", f"/api/nets/{net}/analysis/coverability")
    assert tree["omega_places"] == ["p1"]
    open_editor(page, service, f"#net={net}")
    page.wait_for_selector('[data-testid="canvas"] [data-id="p1"]')
    run_analysis(page, "coverability")
    drawn = page.locator('[data-testid="coverability-tree"] .cov-node')
    assert drawn.count() == len(tree["nodes"])
    # Drawn as a tree: one edge per non-root node, labelled with the transition fired,
    # every child below its parent, every node classed by the server's node kind.
    svg = page.get_by_test_id("coverability-tree")
    children = [n for n in tree["nodes"] if n["parent"] is not None]
    assert svg.locator(".cov-edge").count() == len(children)
    assert sorted(svg.locator(".cov-via").all_text_contents()) == sorted(n["via"] for n in children)
    ys = {
        n["id"]: page.get_by_test_id(f"cov-node-{n['id']}").bounding_box()["y"]
        for n in tree["nodes"]
    }
    for n in children:
        assert ys[n["id"]] > ys[n["parent"]]
    for n in tree["nodes"]:
        cls = page.get_by_test_id(f"cov-node-{n['id']}").get_attribute("class")
        assert f"kind-{n['kind']}" in cls.split()
    omega_node = next(n for n in tree["nodes"] if n["marking"].get("p1", 0) == "omega")
    page.get_by_test_id(f"cov-node-{omega_node['id']}").click()
    assert node(page, "p1").get_attribute("data-tokens") == "omega"
    assert "omega" in node(page, "p1").get_attribute("class")
    assert "ω" in page.locator('[data-testid="canvas"] .tokens[data-place="p1"]').text_content()
    assert (
        f"node {omega_node['id']} ({omega_node['kind']}"
        in page.get_by_test_id("coverability-info").inner_text()
    )
    root = next(n for n in tree["nodes"] if n["parent"] is None)
    page.get_by_test_id(f"cov-node-{root['id']}").click()
    assert node(page, "p1").get_attribute("data-tokens") == "0"


@pytest.mark.slow
def test_a_long_analysis_shows_progress_and_can_be_cancelled(page, service):
    from tests.e2e.conftest import reference

    path = reference("mcc", "Kanban-PT-00005.pnml")  # millions of reachable markings
    open_editor(page, service)
    page.get_by_test_id("import-file").set_input_files(str(path))
    page.wait_for_selector('[data-testid="canvas"] [data-kind="place"]')
    page.get_by_test_id("analysis-kind").select_option("qualitative")
    page.get_by_test_id("btn-analyze").click()
    page.wait_for_selector(
        '[data-testid="analysis-progress"]:has-text("reachability")', timeout=60_000
    )
    job_id = page.evaluate("window.rtm.analysis.job")
    page.get_by_test_id("btn-cancel-analysis").click()
    page.wait_for_selector(
        '[data-testid="analysis-progress"]:has-text("qualitative: cancelled")', timeout=30_000
    )
    assert service.api("GET", f"/api/jobs/{job_id}")["state"] == "cancelled"
    assert page.get_by_test_id("btn-analyze").is_enabled()


def test_non_reversibility_path_is_replayed(page, service):
    # t1 leaves m0 for good; t2 loops on p2, so there is no deadlock but no way back.
    net = make_net(
        service,
        "one way",
        [("p1", 1), ("p2", 0)],
        ["t1", "t2"],
        [("p1", "t1", 1), ("t1", "p2", 1), ("p2", "t2", 1), ("t2", "p2", 1)],
    )
    expected = service.api("POST", f"/api/nets/{net}/analysis/qualitative")
    assert expected["reversible"] is False and expected["deadlock_markings"] == 0
    open_editor(page, service, f"#net={net}")
    page.wait_for_selector('[data-testid="canvas"] [data-id="p2"]')
    run_analysis(page, "qualitative")
    assert page.get_by_test_id("witness-deadlock").count() == 0
    trace = expected["reversibility_counterexample"]
    page.get_by_test_id("witness-reversibility-replay").click()
    for _ in trace:
        page.get_by_test_id("witness-reversibility-next").click()
    # The end of the path: the token is in p2, from where m0 (p1 = 1) cannot come back.
    assert node(page, "p1").get_attribute("data-tokens") == "0"
    assert node(page, "p2").get_attribute("data-tokens") == "1"
    assert (
        page.get_by_test_id("qualitative-figures")
        .locator('[data-figure="reversible"] td')
        .inner_text()
        == "no"
    )

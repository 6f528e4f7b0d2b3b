"""The reachability graph view, names instead of ids in analysis results,
#net= navigation in an open tab, analyses that never save, and the Open
dialog that tells nets apart."""

from __future__ import annotations

import json
from pathlib import Path

from tests.conftest import net_doc
from tests.e2e.conftest import node, open_editor, reference

# Two machines, each idle or busy: 4 markings (closed form), all home markings.
TWO = net_doc(
    "a1>ta>a2>ua>a1 b1>tb>b2>ub>b1",
    name="Net-One",
    as_file=True,
    marking={"a1": 1, "b1": 1},
    places="a1 a2 b1 b2",
    names={
        **{"a1": "A idle", "a2": "A busy", "b1": "B idle", "b2": "B busy"},
        **{"ta": "start A", "ua": "stop A", "tb": "start B", "ub": "stop B"},
    },
    at=(
        "a1 80 80, ta 200 60, a2 320 80, ua 200 120, b1 80 240, tb 200 220, b2 320 240, ub 200 280"
    ),
)


def graph_nodes(page) -> list[dict]:
    g = page.get_by_test_id("reachability-graph")
    nodes = g.locator(".rg-node")
    return [
        {
            k: nodes.nth(i).get_attribute(f"data-{k}")
            for k in ("node", "marking", "initial", "dead", "home", "terminal-scc")
        }
        for i in range(nodes.count())
    ]


def test_reachability_graph_view_marks_and_replays_a_shortest_path(page, service):
    net = service.api("POST", "/api/nets", TWO)["id"]
    api = service.api("GET", f"/api/nets/{net}/reachability-graph")
    open_editor(page, service, f"#net={net}")
    page.wait_for_selector('[data-testid="canvas"] [data-id="b2"]')
    page.get_by_test_id("btn-reachability-graph").click()
    page.wait_for_selector('[data-testid="reachability-graph"] .rg-node')
    shown = graph_nodes(page)
    assert len(shown) == 4 == api["n_states"]
    for n, want in zip(shown, api["nodes"], strict=True):
        order = ["a1", "a2", "b1", "b2"]
        assert n["marking"] == " ".join(
            f"{p}:{want['marking'][p]}" for p in order if p in want["marking"]
        )
        assert n["initial"] == str(want["initial"]).lower()
        assert n["home"] == "true" and n["terminal-scc"] == "0" and n["dead"] == "false"
    labels = page.evaluate(
        "[...document.querySelectorAll('[data-testid=reachability-graph] .rg-via')]"
        ".map((t) => [t.textContent, t.parentElement.querySelector('title').textContent])"
    )
    assert len(labels) == 8
    assert {tuple(x) for x in labels} == {
        ("start A", "transition id ta"),
        ("stop A", "transition id ua"),
        ("start B", "transition id tb"),
        ("stop B", "transition id ub"),
    }
    # The marking with both busy: shown on the canvas, its shortest sequence replayed.
    both = next(n for n in api["nodes"] if n["marking"] == {"a2": 1, "b2": 1})
    page.get_by_test_id(f"rg-node-{both['id']}").click()
    assert [node(page, p).get_attribute("data-tokens") for p in ("a1", "a2", "b1", "b2")] == [
        "0",
        "1",
        "0",
        "1",
    ]
    assert "A busy:1 B busy:1" in page.get_by_test_id("rg-info").inner_text()
    page.get_by_test_id("witness-rg-path-replay").click()
    step = page.get_by_test_id("witness-rg-path-step")
    assert step.inner_text() == "step 0 / 2 (m0)"
    assert node(page, "a1").get_attribute("data-tokens") == "1"
    page.get_by_test_id("witness-rg-path-next").click()
    page.get_by_test_id("witness-rg-path-next").click()
    assert step.inner_text().startswith("step 2 / 2: fired start ")
    assert [node(page, p).get_attribute("data-tokens") for p in ("a2", "b2")] == ["1", "1"]


def test_above_the_limit_the_count_and_the_export_are_offered(page, service):
    net = service.api("POST", "/api/nets", TWO)["id"]
    open_editor(page, service, f"#net={net}")
    page.wait_for_selector('[data-testid="canvas"] [data-id="b2"]')
    page.get_by_test_id("rg-max-states").fill("2")
    page.get_by_test_id("btn-reachability-graph").click()
    limit = page.get_by_test_id("rg-limit")
    limit.wait_for()
    assert "has 4 reachable markings, more than the 2 drawn" in limit.inner_text()
    assert page.locator('[data-testid="reachability-graph"] .rg-node').count() == 2
    href = page.get_by_test_id("rg-export-dot").get_attribute("href")
    assert href.endswith(f"/api/nets/{net}/reachability-graph?format=dot&max_states=4")
    with page.expect_download() as dl:
        page.get_by_test_id("rg-export-graphml").click()
    text = Path(dl.value.path()).read_text(encoding="utf-8")
    assert text.count("<node ") == 4


def test_gspn_results_show_names_with_the_id_on_hover(page, service):
    path = reference("pipe", "gspn1.xml")
    open_editor(page, service)
    page.get_by_test_id("import-file").set_input_files(str(path))
    page.wait_for_selector('[data-testid="canvas"] [data-kind="place"]')
    doc = page.evaluate("window.rtm.doc")
    names = {p["id"]: p["name"] for p in doc["net"]["places"]}
    assert any(k != v and v for k, v in names.items())  # PIPE ids differ from names
    page.get_by_test_id("analysis-kind").select_option("gspn")
    page.get_by_test_id("btn-analyze").click()
    page.wait_for_selector(
        '[data-testid="analysis-progress"]:has-text("gspn: done")', timeout=60_000
    )
    rows = page.locator('[data-testid="gspn-mean-tokens"] tr')
    seen = {}
    for i in range(rows.count()):
        th = rows.nth(i).locator("th")
        seen[rows.nth(i).get_attribute("data-id")] = (th.inner_text(), th.get_attribute("title"))
    assert seen == {p: (names[p] or p, f"id {p}") for p in seen}
    assert set(seen) == set(names)


def test_hash_navigation_switches_nets_asking_about_unsaved_edits(page, service):
    one = service.api("POST", "/api/nets", TWO)["id"]
    other = service.api("POST", "/api/nets", {**TWO, "name": "Net-Two"})["id"]
    open_editor(page, service, f"#net={one}")
    page.wait_for_selector('[data-testid="canvas"] [data-id="b2"]')
    page.evaluate(f"location.hash = 'net={other}'")
    page.wait_for_function(f"window.rtm.netId === {other!r}")
    assert "Net-Two" in page.get_by_test_id("net-title").inner_text()
    # An unsaved edit: the switch asks; keeping the edits keeps the net and its hash.
    node(page, "a1").click()
    page.keyboard.press("+")
    page.evaluate(f"location.hash = 'net={one}'")
    page.get_by_test_id("btn-discard").wait_for()
    page.get_by_role("button", name="Keep editing").click()
    page.wait_for_function(f"location.hash === '#net={other}'")
    assert page.evaluate("window.rtm.netId") == other
    assert page.evaluate("window.rtm.stack.isDirty()") is True
    page.evaluate(f"location.hash = 'net={one}'")
    page.get_by_test_id("btn-discard").click()
    page.wait_for_function(f"window.rtm.netId === {one!r}")
    assert page.evaluate("window.rtm.stack.isDirty()") is False


def test_analyze_never_saves_and_says_what_it_analysed(page, service):
    net = service.api("POST", "/api/nets", TWO)
    open_editor(page, service, f"#net={net['id']}")
    page.wait_for_selector('[data-testid="canvas"] [data-id="b2"]')
    node(page, "a1").click()
    page.keyboard.press("+")  # a1 gets 2 tokens: 6 markings, not 4
    page.get_by_test_id("analysis-kind").select_option("qualitative")
    page.get_by_test_id("btn-analyze").click()
    page.wait_for_selector('[data-testid="analysis-progress"]:has-text("qualitative: done")')
    note = page.get_by_test_id("analysis-unsaved")
    assert note.get_attribute("data-state") == "edits-excluded"
    assert f"saved revision {net['revision']}" in note.inner_text()
    figures = page.get_by_test_id("qualitative-figures")
    assert figures.locator('[data-figure="reachable markings"] td').inner_text() == "4"
    assert service.api("GET", f"/api/nets/{net['id']}")["revision"] == net["revision"]
    assert page.evaluate("window.rtm.stack.isDirty()") is True
    # Save, then analyse: now the edit counts.
    page.get_by_test_id("btn-save-and-analyze").click()
    page.wait_for_selector('[data-testid="analysis-progress"]:has-text("qualitative: done")')
    page.wait_for_function(
        "document.querySelector('[data-figure=\"reachable markings\"] td')?.textContent === '6'"
    )
    assert service.api("GET", f"/api/nets/{net['id']}")["revision"] == net["revision"] + 1
    # A net never saved: nothing is analysed, saving is offered.
    page.get_by_test_id("btn-new").click()
    page.get_by_test_id("btn-analyze").click()
    assert note.get_attribute("data-state") == "never-saved"


def test_open_dialog_tells_two_nets_of_one_name_apart_and_searches(page, service):
    first = service.api("POST", "/api/nets", TWO)["id"]
    small = {
        **TWO,
        "net": {**TWO["net"], "places": TWO["net"]["places"][:2], "arcs": TWO["net"]["arcs"][:4]},
    }
    small["net"]["transitions"] = TWO["net"]["transitions"][:2]
    small["layout"] = {
        "nodes": {
            k: v for k, v in TWO["layout"]["nodes"].items() if k[0] in "atu" and k[-1] in "a12"
        }
    }
    second = service.api("POST", "/api/nets", small)["id"]
    open_editor(page, service)
    page.get_by_test_id("btn-open").click()
    meta1 = page.get_by_test_id(f"open-meta-{first}").inner_text()
    meta2 = page.get_by_test_id(f"open-meta-{second}").inner_text()
    assert first in meta1 and "rev 1" in meta1 and "4 places, 4 transitions, 8 arcs" in meta1
    assert second in meta2 and "2 places, 2 transitions, 4 arcs" in meta2
    page.get_by_test_id("open-search").fill(second)
    assert page.get_by_test_id(f"open-net-{first}").is_hidden()
    assert page.get_by_test_id(f"open-net-{second}").is_visible()
    page.get_by_test_id("open-search").press("Enter")  # filters, does not open
    assert page.get_by_test_id("open-dialog").is_visible()
    page.get_by_test_id(f"open-net-{second}").click()
    page.wait_for_function(f"window.rtm.netId === {second!r}")


def test_semiflows_listed_with_weights_support_and_conserved_sum(page, service):
    net = service.api("POST", "/api/nets", TWO)["id"]
    report = service.api("POST", f"/api/nets/{net}/analysis/qualitative")
    graph = service.api("GET", f"/api/nets/{net}/reachability-graph")
    open_editor(page, service, f"#net={net}")
    page.wait_for_selector('[data-testid="canvas"] [data-id="b2"]')
    page.get_by_test_id("analysis-kind").select_option("qualitative")
    page.get_by_test_id("btn-analyze").click()
    page.wait_for_selector('[data-testid="analysis-progress"]:has-text("qualitative: done")')
    items = page.get_by_test_id("semiflow-list").locator("li")
    shown = [
        (
            items.nth(i).get_attribute("data-kind"),
            json.loads(items.nth(i).get_attribute("data-weights")),
            items.nth(i).get_attribute("data-conserved"),
        )
        for i in range(items.count())
    ]
    assert [(k, w) for k, w, _ in shown] == [("p", f) for f in report["p_semiflows"]] + [
        ("t", f) for f in report["t_semiflows"]
    ]
    for kind, weights, conserved in shown:
        if kind != "p":
            continue
        # The weighted sum is the same in every reachable marking (checked on the graph).
        sums = {sum(w * n["marking"].get(p, 0) for p, w in weights.items()) for n in graph["nodes"]}
        assert sums == {int(conserved)}
    first = items.nth(0)
    assert "A idle" in first.inner_text() and first.inner_text().endswith(
        "= 1 in every reachable marking"
    )
    first.click()
    support = first.get_attribute("data-support").split()
    for p in ("a1", "a2", "b1", "b2"):
        assert ("highlight" in (node(page, p).get_attribute("class") or "")) == (p in support)


BOXES_JS = """() => {
  const r = (e) => e.getBoundingClientRect();
  const nodes = [...document.querySelectorAll('[data-testid=canvas] .layer-nodes [data-kind=place], [data-testid=canvas] .layer-nodes [data-kind=transition]')];
  const box = (b) => [b.left, b.top, b.right, b.bottom];
  return {
    shapes: nodes.map((g) => [g.dataset.id, box(r(g.querySelector('.shape')))]),
    labels: nodes.map((g) => [g.dataset.id, box(r(g.querySelector('.label')))]),
    canvas: box(r(document.querySelector('[data-testid=canvas]'))),
  };
}"""


def _overlap(a, b) -> bool:
    return a[0] < b[2] - 0.5 and b[0] < a[2] - 0.5 and a[1] < b[3] - 0.5 and b[1] < a[3] - 0.5


def test_a_net_without_positions_is_laid_out_by_elk_and_layout_is_one_undo_step(page, service):
    path = reference("mcc", "RobotManipulation-PT-00001.pnml")  # one long row before
    open_editor(page, service)
    page.get_by_test_id("import-file").set_input_files(str(path))
    page.wait_for_selector('[data-testid="canvas"] [data-kind="transition"]', timeout=60_000)
    assert page.evaluate("window.rtm.stack.isDirty()") is False
    got = page.evaluate(BOXES_JS)
    shapes, labels = got["shapes"], got["labels"]
    for i, (a, ba) in enumerate(shapes):
        for b, bb in shapes[i + 1 :]:
            assert not _overlap(ba, bb), f"{a} overlaps {b}"
    for a, la in labels:
        for b, bb in shapes:
            assert not _overlap(la, bb), f"label of {a} over {b}"
    xs = [v for _, s in shapes for v in (s[0], s[2])]
    ys = [v for _, s in shapes for v in (s[1], s[3])]
    drawing = (max(xs) - min(xs)) / (max(ys) - min(ys))
    c = got["canvas"]
    view = (c[2] - c[0]) / (c[3] - c[1])
    assert view / 3 <= drawing <= view * 3, (drawing, view)
    # Layout again after a move: one undo step, and Undo puts the node back.
    first = page.evaluate("Object.keys(window.rtm.doc.layout.nodes)[0]")
    before = page.evaluate(f"({{...window.rtm.doc.layout.nodes[{first!r}]}})")
    page.evaluate(
        f"window.rtm.stack.execute('elements.move', {{ids: [{first!r}], dx: 200, dy: 0}})"
    )
    steps = page.evaluate("window.rtm.stack.undoStack.length")
    page.get_by_test_id("btn-layout").click()
    page.wait_for_function(f"window.rtm.stack.undoStack.length === {steps + 1}", timeout=60_000)
    assert (
        page.evaluate(f"window.rtm.doc.layout.nodes[{first!r}]") == before
    )  # same seed, same drawing
    page.get_by_test_id("btn-undo").click()
    moved = page.evaluate(f"window.rtm.doc.layout.nodes[{first!r}]")
    assert moved == {"x": before["x"] + 200, "y": before["y"]}

"""More editor gestures: inhibitor and weighted arcs, waypoints, zoom about
the cursor, fold/unfold into a macro-place, marking the error-recovery
branches, keyboard tools; and the static page without the service."""

from __future__ import annotations

import functools
import threading
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

from tests.e2e.conftest import ROOT, canvas_point, node, open_editor, reference
from tests.e2e.test_editor import draw_chain


def test_inhibitor_weight_and_waypoints(page, service):
    open_editor(page, service)
    draw_chain(page)
    # An inhibitor arc p2 -o t1 drawn with a waypoint clicked on empty canvas on the way.
    page.get_by_test_id("tool-inhibitor").click()
    node(page, "p2").click()
    page.mouse.click(*canvas_point(page, 380, 300))
    node(page, "t1").click()
    arc = page.evaluate("window.rtm.doc.net.arcs.find((a) => a.kind === 'inhibitor')")
    assert arc["id"] == "p2->t1-o" and arc["source"] == "p2" and arc["target"] == "t1"
    assert page.evaluate("window.rtm.doc.layout.arcs['p2->t1-o']") == [{"x": 380, "y": 300}]
    # An inhibitor arc from a transition is refused with a message naming the rule.
    node(page, "t1").click()
    node(page, "p1").click()
    assert (
        "inhibitor arc must go from a place" in page.get_by_test_id("msg-error").first.inner_text()
    )
    # Weight through the properties panel; drawn as a label.
    page.get_by_test_id("tool-select").click()
    page.locator('[data-id="p1->t1"] .hit').click(force=True)
    page.get_by_test_id("prop-weight").fill("3")
    page.get_by_test_id("prop-weight").press("Enter")
    assert page.locator('[data-id="p1->t1"] .weight').text_content() == "3"
    # Double-click on an arc adds a waypoint where clicked; on the waypoint removes it.
    a, b = canvas_point(page, 260, 200)
    page.mouse.dblclick(a, b)
    pts = page.evaluate("window.rtm.doc.layout.arcs['p1->t1']")
    assert pts == [{"x": 260, "y": 200}]
    page.mouse.dblclick(a, b)
    assert page.evaluate("window.rtm.doc.layout.arcs['p1->t1'] ?? null") is None


def test_wheel_zoom_keeps_the_point_under_the_cursor_and_fit_shows_all(page, service):
    open_editor(page, service)
    draw_chain(page)
    x, y = canvas_point(page, 440, 200)  # p2's centre
    before = node(page, "p2").locator(".shape").bounding_box()
    page.mouse.move(x, y)
    page.mouse.wheel(0, -400)
    page.wait_for_function("window.rtm.view.k > 1.2")
    after = node(page, "p2").locator(".shape").bounding_box()
    assert after["width"] > before["width"] * 1.2
    assert (
        abs(after["x"] + after["width"] / 2 - x) < 3
        and abs(after["y"] + after["height"] / 2 - y) < 3
    )
    page.keyboard.press("f")
    canvas = page.get_by_test_id("canvas").bounding_box()
    for n in ("p1", "t1", "p2"):
        bb = node(page, n).bounding_box()
        assert canvas["x"] <= bb["x"] and bb["x"] + bb["width"] <= canvas["x"] + canvas["width"]


def test_fold_a_concurrent_branch_into_a_macro_place_and_unfold(page, service):
    open_editor(page, service)
    draw_chain(page)
    node(page, "p2").click()
    page.get_by_test_id("prop-tokens").fill("2")
    page.get_by_test_id("prop-tokens").press("Enter")
    # Select t1 and p2 with shift-clicks and fold them.
    node(page, "t1").click()
    node(page, "p2").click(modifiers=["Shift"])
    page.get_by_test_id("btn-fold").click()
    macro = page.locator('[data-testid="canvas"] [data-kind="macro"]')
    assert macro.count() == 1
    assert node(page, "t1").count() == 0 and node(page, "p2").count() == 0
    # p1's arc now goes into the macro-place.
    assert page.locator('[data-testid="canvas"] [data-kind="arc"]').count() == 1
    # The net is unchanged; the fold is layout, one undo step.
    assert page.evaluate("window.rtm.doc.layout.folds") == {"macro1": ["t1", "p2"]}
    assert len(page.evaluate("window.rtm.doc.net.places")) == 2
    assert page.evaluate("window.rtm.stack.undoStack.length") == 7
    # The macro-place holds the tokens of the places folded into it.
    assert macro.get_attribute("data-tokens") == "2"
    page.get_by_test_id("btn-unfold").click()
    assert node(page, "t1").count() == 1 and macro.count() == 0
    assert page.evaluate("window.rtm.doc.layout.folds") == {}
    page.keyboard.press("Control+z")
    assert macro.count() == 1 and node(page, "t1").count() == 0


def test_mark_and_hide_error_branches_of_the_puma_net(page, service):
    open_editor(page, service, "#net=puma_pick_and_place")
    page.wait_for_selector('[data-testid="canvas"] [data-id="recover"]')
    page.evaluate(
        "window.rtm.stack.execute('hidden.set', {ids: window.rtm.doc.interpretation.hidden, hidden: false})"
    )
    assert page.evaluate("window.rtm.doc.interpretation.hidden") == []
    page.get_by_test_id("btn-mark-errors").click()
    hidden = set(page.evaluate("window.rtm.doc.interpretation.hidden"))
    tasks = page.evaluate("window.rtm.doc.interpretation.primitive_tasks")
    errors = {t for task in tasks for t in task["error_transitions"] + task["failure_transitions"]}
    # The recovery task's own exits belong to the branch; the other tasks' successes do not.
    successes = {
        t for task in tasks if task["place"] not in hidden for t in task["success_transitions"]
    }
    assert errors <= hidden and "recover" in hidden and not (successes & hidden)
    page.keyboard.press("h")
    assert node(page, "recover").count() == 0 and node(page, "locate").count() == 1


def test_static_page_without_the_service_imports_pnml_locally(page):
    page.console_watch.allow("404")  # the health probe of a static server
    handler = functools.partial(SimpleHTTPRequestHandler, directory=str(ROOT / "frontend"))
    handler.log_message = lambda *a: None
    httpd = ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    try:
        page.goto(f"http://127.0.0.1:{httpd.server_address[1]}/index.html")
        page.wait_for_selector('[data-testid="server-status"][data-state="offline"]')
        path = reference("mcc", "Philosophers-PT-000005.pnml")
        page.get_by_test_id("import-file").set_input_files(str(path))
        page.wait_for_selector('[data-testid="canvas"] [data-kind="place"]')
        text = path.read_text()
        assert page.locator('[data-testid="canvas"] [data-kind="place"]').count() == text.count(
            "<place "
        )
        assert page.locator('[data-testid="canvas"] [data-kind="arc"]').count() == text.count(
            "<arc "
        )
        # Saved in the browser; a reload finds it again.
        page.get_by_test_id("btn-save").click()
        page.reload()
        page.wait_for_selector('[data-testid="canvas"] [data-kind="place"]')
        assert page.locator('[data-testid="canvas"] [data-kind="place"]').count() == text.count(
            "<place "
        )
    finally:
        httpd.shutdown()
        httpd.server_close()


def test_export_json_and_pnml(page, service):
    import json
    import xml.etree.ElementTree as ET

    open_editor(page, service)
    draw_chain(page)
    node(page, "p1").click()
    page.get_by_test_id("prop-tokens").fill("2")
    page.get_by_test_id("prop-tokens").press("Enter")
    with page.expect_download() as d:
        page.get_by_test_id("btn-export-json").click()
    doc = json.loads(Path(d.value.path()).read_text(encoding="utf-8"))
    assert doc == page.evaluate("window.rtm.doc")
    # The service accepts the exported document as it is.
    assert service.api("POST", "/api/validate", doc)["valid"] is True
    page.get_by_test_id("btn-save").click()
    page.wait_for_selector('[data-testid="net-title"]:has-text("revision 1")')
    with page.expect_download() as d:
        page.get_by_test_id("btn-export-pnml").click()
    root = ET.parse(d.value.path()).getroot()
    places = [e for e in root.iter() if e.tag.endswith("place")]
    arcs = [e for e in root.iter() if e.tag.endswith("arc")]
    assert sorted(p.get("id") for p in places) == ["p1", "p2"]
    assert len(arcs) == 2
    marking = [
        e
        for p in places
        if p.get("id") == "p1"
        for e in p.iter()
        if e.tag.endswith("initialMarking")
    ]
    assert "".join(marking[0].itertext()).strip() == "2"


def test_drag_to_connect_and_move_a_multi_selection(page, service):
    open_editor(page, service)
    page.get_by_test_id("tool-place").click()
    page.mouse.click(*canvas_point(page, 200, 200))
    page.get_by_test_id("tool-transition").click()
    page.mouse.click(*canvas_point(page, 360, 200))
    # Arc by dragging from the place to the transition (press, move, release).
    page.get_by_test_id("tool-arc").click()
    page.mouse.move(*canvas_point(page, 200, 200))
    page.mouse.down()
    page.mouse.move(*canvas_point(page, 300, 210), steps=4)
    page.mouse.move(*canvas_point(page, 360, 200), steps=2)
    page.mouse.up()
    assert page.evaluate("window.rtm.doc.net.arcs.map((a) => a.id)") == ["p1->t1"]
    # Select both (shift-click), drag one: both move by the same snapped offset, one undo step.
    page.get_by_test_id("tool-select").click()
    node(page, "p1").click()
    node(page, "t1").click(modifiers=["Shift"])
    steps = page.evaluate("window.rtm.stack.undoStack.length")
    page.mouse.move(*canvas_point(page, 360, 200))
    page.mouse.down()
    page.mouse.move(*canvas_point(page, 400, 260), steps=6)
    page.mouse.up()
    layout = page.evaluate("window.rtm.doc.layout.nodes")
    assert layout["p1"] == {"x": 240, "y": 260} and layout["t1"] == {"x": 400, "y": 260}
    assert page.evaluate("window.rtm.stack.undoStack.length") == steps + 1
    # Arrow keys nudge the selection by one grid step.
    page.keyboard.press("ArrowUp")
    assert page.evaluate("window.rtm.doc.layout.nodes.p1") == {"x": 240, "y": 240}


def test_the_browser_pnml_reader_places_woped_nodes_as_the_service_does(page, service):
    """The static page's own PNML reader (no service) and the service's read
    a WoPeD file to the same node centres (WoPeD writes top-left corners)."""
    from backend.petri.io import load_net_file

    path = reference("woped", "MailboxUnbounded.pnml")
    open_editor(page, service)
    nodes = page.evaluate(
        "async (text) => (await import('/src/editor/pnml.js')).pnmlToDocument(text).layout.nodes",
        path.read_text(),
    )
    expected = {k: {"x": p.x, "y": p.y} for k, p in load_net_file(path).layout.nodes.items()}
    assert nodes == expected

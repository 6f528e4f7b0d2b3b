"""The editor in a real browser against the real service."""

from __future__ import annotations

import json

from tests.e2e.conftest import ARTIFACTS, canvas_point, node, open_editor, reference


def draw_chain_with_events(page, events: str = "ok, fault") -> None:
    """:func:`draw_chain`, then the net's events declared (a click on empty canvas)."""
    draw_chain(page)
    page.mouse.click(*canvas_point(page, 700, 500))
    page.get_by_test_id("prop-events").fill(events)
    page.get_by_test_id("prop-events").press("Enter")


def draw_chain(page) -> None:
    """p1 -> t1 -> p2 drawn with the mouse: tools, clicks on empty canvas, arcs node to node."""
    page.get_by_test_id("tool-place").click()
    page.mouse.click(*canvas_point(page, 200, 200))
    page.get_by_test_id("tool-transition").click()
    page.mouse.click(*canvas_point(page, 320, 200))
    page.get_by_test_id("tool-place").click()
    page.mouse.click(*canvas_point(page, 440, 200))
    page.get_by_test_id("tool-arc").click()
    node(page, "p1").click()
    node(page, "t1").click()
    node(page, "t1").click()
    node(page, "p2").click()
    page.get_by_test_id("tool-select").click()


def test_draw_set_properties_save_reload_and_find(page, service):
    open_editor(page, service)
    draw_chain(page)
    assert node(page, "p1").get_attribute("data-kind") == "place"
    assert node(page, "t1").get_attribute("data-kind") == "transition"
    assert page.locator('[data-kind="arc"]').count() == 2
    # The first place sits where it was clicked (snapped to the 20 px grid, zoom 1).
    box = node(page, "p1").bounding_box()
    cx, cy = canvas_point(page, 200, 200)
    assert (
        abs(box["x"] + box["width"] / 2 - cx) <= 10 and abs(box["y"] + box["height"] / 2 - cy) <= 25
    )

    node(page, "p1").click()
    page.get_by_test_id("prop-tokens").fill("2")
    page.get_by_test_id("prop-tokens").press("Enter")
    page.get_by_test_id("prop-name").fill("Start")
    page.get_by_test_id("prop-name").press("Enter")
    page.get_by_test_id("prop-role").select_option("control")
    assert node(page, "p1").get_attribute("data-tokens") == "2"
    node(page, "p2").click()
    page.get_by_test_id("prop-role").select_option("primitive_task")
    page.get_by_test_id("action-name-0").fill("grip")
    page.get_by_test_id("action-name-0").press("Enter")
    page.get_by_test_id("action-reliability-0").fill("0.9")
    page.get_by_test_id("action-reliability-0").press("Enter")
    page.get_by_test_id("action-location-0").fill("puma")
    page.get_by_test_id("action-location-0").press("Enter")
    page.mouse.click(*canvas_point(page, 700, 500))  # empty canvas: the document panel
    page.get_by_test_id("prop-doc-name").fill("e2e chain")
    page.get_by_test_id("prop-doc-name").press("Enter")

    page.get_by_test_id("btn-save").click()
    page.wait_for_selector('[data-testid="net-title"]:has-text("revision 1")')
    assert "net=" in page.url

    page.reload()
    page.wait_for_selector('[data-testid="server-status"][data-state="online"]')
    page.wait_for_selector('[data-testid="canvas"] [data-id="p2"]')
    assert node(page, "p1").get_attribute("data-tokens") == "2"
    doc = page.evaluate("window.rtm.doc")
    assert doc["name"] == "e2e chain"
    assert {p["id"]: p["role"] for p in doc["net"]["places"]} == {
        "p1": "control",
        "p2": "primitive_task",
    }
    task = doc["interpretation"]["primitive_tasks"][0]
    assert task["actions"][0] | {} == {
        **task["actions"][0],
        "name": "grip",
        "reliability": 0.9,
        "location": "puma",
    }
    # The service holds the same document (an independent read over HTTP).
    net_id = page.evaluate("window.rtm.netId")
    stored = service.api("GET", f"/api/nets/{net_id}")
    assert stored["document"]["net"]["arcs"] == doc["net"]["arcs"]
    # And the open dialog lists it by name.
    page.get_by_test_id("btn-open").click()
    page.wait_for_selector(f'[data-testid="open-net-{net_id}"]')
    assert page.get_by_test_id(f"open-net-{net_id}").inner_text() == "e2e chain"
    page.keyboard.press("Escape")


def test_undo_redo_buttons_and_keys(page, service):
    open_editor(page, service)
    draw_chain(page)
    count = lambda: page.locator('[data-testid="canvas"] [data-kind]').count()  # noqa: E731
    assert count() == 5
    page.get_by_test_id("btn-undo").click()  # the last arc
    assert count() == 4
    page.keyboard.press("Control+z")  # the first arc
    assert count() == 3
    page.get_by_test_id("btn-redo").click()
    page.keyboard.press("Control+Shift+z")
    assert count() == 5
    # Dragging a node is one undo step, whatever the number of mouse moves.
    t1 = node(page, "t1")
    drawn_at = lambda: (t1.get_attribute("data-x"), t1.get_attribute("data-y"))  # noqa: E731
    before = drawn_at()
    b = node(page, "t1").bounding_box()
    page.mouse.move(b["x"] + b["width"] / 2, b["y"] + b["height"] / 2)
    page.mouse.down()
    for i in range(1, 8):
        page.mouse.move(b["x"] + b["width"] / 2 + 10 * i, b["y"] + b["height"] / 2 + 6 * i)
    page.mouse.up()
    moved = drawn_at()
    assert moved != before
    page.keyboard.press("Control+z")
    assert drawn_at() == before
    page.keyboard.press("Control+y")
    assert drawn_at() == moved
    # Rubber band over everything, delete, undo brings all back.
    page.mouse.move(*canvas_point(page, 120, 120))
    page.mouse.down()
    page.mouse.move(*canvas_point(page, 600, 320), steps=5)
    page.mouse.up()
    assert page.evaluate("window.rtm.selection.size") == 3
    page.keyboard.press("Delete")
    assert count() == 0
    page.keyboard.press("Control+z")
    assert count() == 5
    # Copy/paste: three nodes and the two arcs between them.
    page.keyboard.press("Control+a")
    page.keyboard.press("Control+c")
    page.keyboard.press("Control+v")
    assert count() == 10


def test_condition_live_validation_marks_the_position(page, service):
    open_editor(page, service)
    draw_chain_with_events(page)
    node(page, "t1").click()
    field = page.get_by_test_id("prop-condition")
    field.fill("ok and (fault")
    err = page.get_by_test_id("condition-error")
    assert "at position 13" in err.inner_text()
    assert "expected ')'" in err.inner_text()
    assert page.locator(".cond-marker").inner_text().splitlines()[1] == " " * 13 + "^"
    field.fill("ok and not fault")
    field.press("Enter")
    assert err.inner_text() == ""
    assert page.evaluate("window.rtm.doc.interpretation.conditions.t1") == "ok and not fault"
    # The service agrees: it accepts the document with this condition.
    doc = page.evaluate("window.rtm.doc")
    assert service.api("POST", "/api/validate", doc)["valid"] is True


def test_import_pnml_without_positions_is_laid_out(page, service):
    path = reference("mcc", "Philosophers-PT-000005.pnml")
    open_editor(page, service)
    page.get_by_test_id("import-file").set_input_files(str(path))
    page.wait_for_selector('[data-testid="canvas"] [data-kind="place"]')
    places = page.locator('[data-testid="canvas"] [data-kind="place"]').count()
    transitions = page.locator('[data-testid="canvas"] [data-kind="transition"]').count()
    # Independent count of the file's places and transitions.
    text = path.read_text()
    assert places == text.count("<place ")
    assert transitions == text.count("<transition ")
    layout = page.evaluate("window.rtm.doc.layout.nodes")
    points = {(p["x"], p["y"]) for p in layout.values()}
    assert len(layout) == places + transitions and len(points) == len(layout)


def test_save_conflict_is_shown_and_resolved(page, service):
    page.console_watch.allow("409 (Conflict)")  # the stale save, on purpose
    open_editor(page, service)
    draw_chain(page)
    page.get_by_test_id("btn-save").click()
    page.wait_for_selector('[data-testid="net-title"]:has-text("revision 1")')
    net_id = page.evaluate("window.rtm.netId")
    # Someone else saves revision 2 in between.
    other = service.api("GET", f"/api/nets/{net_id}")
    other["document"]["name"] = "theirs"
    service.api("PUT", f"/api/nets/{net_id}", {"base_revision": 1, "document": other["document"]})
    node(page, "p1").click()
    page.get_by_test_id("prop-tokens").fill("3")
    page.get_by_test_id("prop-tokens").press("Enter")
    page.get_by_test_id("btn-save").click()
    dialog = page.get_by_test_id("conflict-dialog")
    dialog.wait_for()
    assert "revision 2" in page.get_by_test_id("conflict-info").inner_text()
    assert "theirs" in page.get_by_test_id("conflict-info").inner_text()
    page.get_by_test_id("btn-conflict-mine").click()
    page.wait_for_selector('[data-testid="net-title"]:has-text("revision 3")')
    stored = service.api("GET", f"/api/nets/{net_id}")
    assert stored["revision"] == 3
    assert stored["document"]["net"]["places"][0]["initial_tokens"] == 3
    history = service.api("GET", f"/api/nets/{net_id}/history")
    assert [h["revision"] for h in history][-3:] == [1, 2, 3] or sorted(
        h["revision"] for h in history
    ) == [1, 2, 3]


def test_history_restore(page, service):
    open_editor(page, service)
    draw_chain(page)
    page.get_by_test_id("btn-save").click()
    page.wait_for_selector('[data-testid="net-title"]:has-text("revision 1")')
    page.keyboard.press("Control+a")
    page.keyboard.press("Delete")
    page.get_by_test_id("btn-save").click()
    page.wait_for_selector('[data-testid="net-title"]:has-text("revision 2")')
    assert page.locator('[data-testid="canvas"] [data-kind="place"]').count() == 0
    page.get_by_test_id("btn-history").click()
    page.get_by_test_id("restore-1").click()
    page.wait_for_selector('[data-testid="canvas"] [data-id="p2"]')
    assert page.locator('[data-testid="canvas"] [data-kind="place"]').count() == 2
    assert page.evaluate("window.rtm.revision") == 3


def test_editor_screenshot_of_the_puma_example(page, service):
    open_editor(page, service, "#net=puma_pick_and_place")
    page.wait_for_selector('[data-testid="canvas"] [data-id="locate"]')
    places = service.api("GET", "/api/nets/puma_pick_and_place")["document"]["net"]["places"]
    assert page.locator('[data-testid="canvas"] [data-kind="place"]').count() == len(places)
    # Hide the error-recovery branches: exactly the document's hidden list disappears.
    hidden = page.evaluate("window.rtm.doc.interpretation.hidden")
    assert hidden
    page.get_by_test_id("btn-hide-errors").click()
    for h in hidden:
        assert node(page, h).count() == 0
    page.get_by_test_id("btn-hide-errors").click()
    assert node(page, hidden[0]).count() == 1
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "editor.png"))
    assert json.loads(page.evaluate("JSON.stringify(window.rtm.doc.layout.nodes.locate)"))

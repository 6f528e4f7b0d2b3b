"""The editor points a PIPE, GreatSPN or Groot user checks first: labels
dragged and saved, folds saved with the net, rubber band then move, snap
on and off, waypoint drag, copy/paste into another net and another tab,
the keyboard help, and every field of the properties panel written through
the UI and read back from the service."""

from __future__ import annotations

import json

from tests.conftest import example_doc
from tests.e2e.conftest import ARTIFACTS, ROOT, canvas_point, node, open_editor
from tests.e2e.test_editor import draw_chain, draw_chain_with_events


def centre(box: dict) -> tuple[float, float]:
    return box["x"] + box["width"] / 2, box["y"] + box["height"] / 2


def drag(page, start: tuple[float, float], end: tuple[float, float], steps: int = 6) -> None:
    page.mouse.move(*start)
    page.mouse.down()
    page.mouse.move(*end, steps=steps)
    page.mouse.up()


def undo_steps(page) -> int:
    return page.evaluate("window.rtm.stack.undoStack.length")


def save_and_wait(page, revision: int) -> None:
    page.get_by_test_id("btn-save").click()
    page.wait_for_selector(f'[data-testid="net-title"]:has-text("revision {revision}")')


def test_drag_a_label_one_undo_step_saved_and_reloaded(page, service):
    open_editor(page, service)
    draw_chain(page)
    label = node(page, "p1").locator(".label")
    before = centre(label.bounding_box())
    steps = undo_steps(page)
    drag(page, before, (before[0] + 40, before[1] - 60), steps=8)
    after = centre(label.bounding_box())
    # Zoom 1: the label moved with the pointer, the node did not.
    assert abs(after[0] - before[0] - 40) < 1.5 and abs(after[1] - before[1] + 60) < 1.5
    assert page.evaluate("window.rtm.doc.layout.nodes.p1") == {"x": 200, "y": 200}
    assert page.evaluate("window.rtm.doc.layout.labels.p1") == {"x": 40, "y": 32 - 60}
    assert undo_steps(page) == steps + 1
    page.keyboard.press("Control+z")
    assert page.evaluate("'p1' in window.rtm.doc.layout.labels") is False
    back = centre(label.bounding_box())
    assert abs(back[0] - before[0]) < 1.5 and abs(back[1] - before[1]) < 1.5
    page.keyboard.press("Control+y")
    save_and_wait(page, 1)
    net_id = page.evaluate("window.rtm.netId")
    stored = service.api("GET", f"/api/nets/{net_id}")["document"]
    assert stored["layout"]["labels"] == {"p1": {"x": 40.0, "y": -28.0}}
    page.reload()
    page.wait_for_selector('[data-testid="canvas"] [data-id="p1"]')
    text = node(page, "p1").locator(".label")

    def offset() -> tuple[float, float]:
        """Where the label is drawn from its node (the node's parts sit in net coordinates)."""
        p1 = node(page, "p1")
        x = float(text.get_attribute("x")) - float(p1.get_attribute("data-x"))
        return x, float(text.get_attribute("y")) - float(p1.get_attribute("data-y"))

    assert offset() == (40, -28)
    # The properties panel puts it back, one more undo step.
    node(page, "p1").locator(".shape").click()
    page.get_by_test_id("btn-label-reset").click()
    assert page.evaluate("window.rtm.doc.layout.labels") == {}
    assert offset() == (0, 32)


def test_fold_branches_save_reload_still_folded_drag_and_unfold(page, service):
    doc = example_doc("fig1a.json")
    doc["name"] = "fig1a fold e2e"
    net_id = service.api("POST", "/api/nets", doc)["id"]
    open_editor(page, service, f"#net={net_id}")
    page.wait_for_selector('[data-testid="canvas"] [data-id="t4"]')
    node(page, "t1").click()
    node(page, "t4").click(modifiers=["Shift"])
    page.get_by_test_id("btn-fold-branches").click()
    macro = page.locator('[data-testid="canvas"] [data-kind="macro"]')
    assert macro.count() == 1
    # By Fig. 1 a: the branches p2 -> t2 -> p4 and p3 -> t3 -> p5, p6 lie between t1 and t4.
    region = ["p2", "p3", "p4", "p5", "p6", "t2", "t3"]
    folds = page.evaluate("window.rtm.doc.layout.folds")
    assert list(folds) == ["macro1"] and sorted(folds["macro1"]) == region
    assert all(node(page, n).count() == 0 for n in region)
    assert macro.locator(".label").text_content() == "(p2 p4) || (p3 p5 p6)"
    assert page.get_by_test_id("macro-label").inner_text() == "(p2 p4) || (p3 p5 p6)"
    save_and_wait(page, 2)
    stored = service.api("GET", f"/api/nets/{net_id}")["document"]["layout"]["folds"]
    assert {k: sorted(v) for k, v in stored.items()} == {"macro1": region}

    page.reload()
    page.wait_for_selector('[data-testid="canvas"] [data-kind="macro"]')
    assert macro.count() == 1 and node(page, "p2").count() == 0
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "editor_fig1a_folded.png"))
    # Dragging the macro-place moves the nodes it stands for, all by one whole grid offset.
    nodes_before = page.evaluate("window.rtm.doc.layout.nodes")
    start = centre(macro.locator(".shape.outer").bounding_box())
    drag(page, start, (start[0] + 70, start[1] + 45))
    nodes_after = page.evaluate("window.rtm.doc.layout.nodes")
    deltas = {
        (nodes_after[n]["x"] - nodes_before[n]["x"], nodes_after[n]["y"] - nodes_before[n]["y"])
        for n in region
    }
    assert len(deltas) == 1
    (dx, dy) = deltas.pop()
    assert (dx, dy) != (0, 0) and dx % 20 == 0 and dy % 20 == 0
    for n in ("p1", "t1", "t4", "p8"):
        assert nodes_after[n] == nodes_before[n]
    # The macro-place is drawn at the centroid of its nodes.
    cx = sum(nodes_after[n]["x"] for n in region) / len(region)
    cy = sum(nodes_after[n]["y"] for n in region) / len(region)
    ring = macro.locator(".shape.outer")
    for drawn in (
        (float(macro.get_attribute("data-x")), float(macro.get_attribute("data-y"))),
        (float(ring.get_attribute("cx")), float(ring.get_attribute("cy"))),
    ):
        assert abs(drawn[0] - cx) < 1e-9 and abs(drawn[1] - cy) < 1e-9

    # Double-click unfolds; saved, the service holds no fold any more.
    box = macro.locator(".shape.outer").bounding_box()
    page.mouse.dblclick(*centre(box))
    assert macro.count() == 0 and all(node(page, n).count() == 1 for n in region)
    save_and_wait(page, 3)
    assert service.api("GET", f"/api/nets/{net_id}")["document"]["layout"]["folds"] == {}


def test_rubber_band_select_then_move_and_shift_band_adds(page, service):
    open_editor(page, service)
    draw_chain(page)  # p1 (200, 200), t1 (320, 200), p2 (440, 200)
    page.mouse.click(*canvas_point(page, 700, 500))
    # A band around p1 and t1 only.
    drag(page, canvas_point(page, 150, 140), canvas_point(page, 370, 260))
    assert sorted(page.evaluate("[...window.rtm.selection]")) == ["p1", "t1"]
    steps = undo_steps(page)
    drag(page, canvas_point(page, 320, 200), canvas_point(page, 360, 280))
    layout = page.evaluate("window.rtm.doc.layout.nodes")
    assert layout == {
        "p1": {"x": 240, "y": 280},
        "t1": {"x": 360, "y": 280},
        "p2": {"x": 440, "y": 200},
    }
    assert undo_steps(page) == steps + 1
    # Shift + band adds p2 to the selection.
    page.keyboard.down("Shift")
    drag(page, canvas_point(page, 400, 150), canvas_point(page, 480, 250))
    page.keyboard.up("Shift")
    assert sorted(page.evaluate("[...window.rtm.selection]")) == ["p1", "p2", "t1"]
    page.keyboard.press("Control+z")
    assert page.evaluate("window.rtm.doc.layout.nodes.p1") == {"x": 200, "y": 200}


def test_snap_off_and_on_and_a_waypoint_dragged(page, service):
    open_editor(page, service)
    draw_chain(page)
    page.get_by_test_id("btn-snap").click()
    assert "active" not in (page.get_by_test_id("btn-snap").get_attribute("class") or "")
    page.get_by_test_id("tool-place").click()
    page.mouse.click(*canvas_point(page, 205, 347))
    assert page.evaluate("window.rtm.doc.layout.nodes.p3") == {"x": 205, "y": 347}
    page.get_by_test_id("btn-snap").click()
    page.mouse.click(*canvas_point(page, 305, 347))
    assert page.evaluate("window.rtm.doc.layout.nodes.p4") == {"x": 300, "y": 340}
    # A waypoint on p1->t1 (double-click), then dragged by its handle (snapped), one undo step.
    page.get_by_test_id("tool-select").click()
    page.mouse.dblclick(*canvas_point(page, 260, 200))
    assert page.evaluate("window.rtm.doc.layout.arcs['p1->t1']") == [{"x": 260, "y": 200}]
    handle = page.locator('[data-testid="canvas"] .handle[data-arc="p1->t1"]')
    assert handle.count() == 1
    steps = undo_steps(page)
    drag(page, centre(handle.bounding_box()), canvas_point(page, 283, 139))
    assert page.evaluate("window.rtm.doc.layout.arcs['p1->t1']") == [{"x": 280, "y": 140}]
    assert undo_steps(page) == steps + 1
    page.keyboard.press("Control+z")
    assert page.evaluate("window.rtm.doc.layout.arcs['p1->t1']") == [{"x": 260, "y": 200}]


def test_copy_in_one_net_paste_into_another_and_into_another_tab(page, service):
    open_editor(page, service)
    draw_chain_with_events(page)
    node(page, "t1").click()
    page.get_by_test_id("prop-condition").fill("ok and not fault")
    page.get_by_test_id("prop-condition").press("Enter")
    save_and_wait(page, 1)
    page.keyboard.press("Control+a")
    page.keyboard.press("Control+c")
    # A new net: declare another event, paste.
    page.get_by_test_id("btn-new").click()
    page.wait_for_function("window.rtm.doc.net.places.length === 0")
    page.mouse.click(*canvas_point(page, 700, 500))
    page.get_by_test_id("prop-events").fill("other")
    page.get_by_test_id("prop-events").press("Enter")
    page.mouse.click(*canvas_point(page, 700, 500))  # keys go to the canvas, not the field
    page.keyboard.press("Control+v")
    doc = page.evaluate("window.rtm.doc")
    assert sorted(p["id"] for p in doc["net"]["places"]) == ["p1", "p2"]
    assert doc["interpretation"]["events"] == ["other", "ok", "fault"]
    assert doc["interpretation"]["conditions"] == {"t1": "ok and not fault"}
    # The service accepts the pasted net as it is and stores it.
    save_and_wait(page, 1)
    net_b = page.evaluate("window.rtm.netId")
    stored = service.api("GET", f"/api/nets/{net_b}")["document"]
    assert stored["interpretation"]["conditions"] == {"t1": "ok and not fault"}
    assert len(stored["net"]["arcs"]) == 2
    # Another tab of the same browser pastes the same copy.
    other = page.context.new_page()
    try:
        other.goto(service.url + "/")
        other.wait_for_selector('[data-testid="server-status"][data-state="online"]')
        other.locator('[data-testid="canvas"]').click(position={"x": 700, "y": 500})
        other.keyboard.press("Control+v")
        assert other.locator('[data-testid="canvas"] [data-kind="place"]').count() == 2
        assert other.evaluate("window.rtm.doc.interpretation.events") == ["ok", "fault"]
    finally:
        other.close()


def test_help_lists_the_keys_and_the_listed_keys_work(page, service):
    open_editor(page, service)
    page.locator('[data-testid="canvas"]').click(position={"x": 700, "y": 500})
    page.keyboard.press("?")
    dialog = page.get_by_test_id("help-dialog")
    dialog.wait_for()
    rows = {
        r.locator("th").inner_text(): r.locator("td").inner_text()
        for r in dialog.locator("tr").all()
    }
    assert "undo" in rows["Ctrl+Z"] and "fit" in rows["F"] and "help" in rows["?"]
    page.get_by_test_id("btn-help-close").click()
    dialog.wait_for(state="detached")
    # The tool keys of the table select their tools.
    for key, tool in (("P", "place"), ("T", "transition"), ("A", "arc"), ("I", "inhibitor")):
        assert key in rows and tool in rows[key]
        page.keyboard.press(key.lower())
        assert page.get_by_test_id(f"tool-{tool}").get_attribute("aria-pressed") == "true"
    page.keyboard.press("v")
    assert page.get_by_test_id("tool-select").get_attribute("aria-pressed") == "true"
    # The toolbar button opens the same table.
    page.get_by_test_id("btn-help").click()
    assert page.get_by_test_id("help-dialog").locator("tr").count() == len(rows)
    page.keyboard.press("Escape")
    dialog.wait_for(state="detached")


def fill(page, testid: str, value: str) -> None:
    page.get_by_test_id(testid).fill(value)
    page.get_by_test_id(testid).press("Enter")


def test_every_field_of_the_properties_panel_reaches_the_service(page, service):
    open_editor(page, service)
    draw_chain(page)
    # A second output transition of p2, for a success and an error exit.
    page.get_by_test_id("tool-transition").click()
    page.mouse.click(*canvas_point(page, 560, 200))
    page.mouse.click(*canvas_point(page, 560, 320))
    page.get_by_test_id("tool-arc").click()
    for s, t in (("p2", "t2"), ("p2", "t3")):
        node(page, s).click()
        node(page, t).click()
    page.get_by_test_id("tool-select").click()
    page.mouse.click(*canvas_point(page, 700, 500))
    fill(page, "prop-events", "done")
    # Place p1: id, capacity (a token count above it is refused by name), role control.
    node(page, "p1").click()
    fill(page, "prop-id", "start")
    fill(page, "prop-capacity", "2")
    fill(page, "prop-tokens", "3")
    assert (
        "start: initial_tokens 3 exceeds capacity 2"
        in page.get_by_test_id("msg-error").first.inner_text()
    )
    fill(page, "prop-tokens", "1")
    page.get_by_test_id("prop-role").select_option("control")
    # Place p2: a primitive task with two actions (one added, one removed), exits, required R, sojourn rate.
    node(page, "p2").click()
    page.get_by_test_id("prop-role").select_option("primitive_task")
    fill(page, "action-name-0", "grip")
    fill(page, "action-cost-0", "2.5")
    fill(page, "action-reliability-0", "0.9")
    fill(page, "action-duration-0", "4")
    fill(page, "action-location-0", "puma")
    page.get_by_test_id("action-add").click()
    page.get_by_test_id("action-add").click()
    fill(page, "action-name-2", "suck")
    fill(page, "action-reliability-2", "0.7")
    page.get_by_test_id("action-remove-1").click()
    page.get_by_test_id("exit-t2").select_option("success")
    page.get_by_test_id("exit-t3").select_option("error")
    fill(page, "prop-required-r", "0.8")
    fill(page, "prop-place-rate", "0.5")
    page.get_by_test_id("prop-hidden").check()
    # Transitions: GSPN timing of each kind, a condition.
    node(page, "t2").click()
    page.get_by_test_id("prop-timing-kind").select_option("timed")
    fill(page, "prop-rate", "2")
    page.get_by_test_id("prop-server").select_option("infinite")
    fill(page, "prop-priority", "1")
    fill(page, "prop-condition", "done")
    node(page, "t3").click()
    page.get_by_test_id("prop-timing-kind").select_option("immediate")
    fill(page, "prop-weight", "3")
    fill(page, "prop-priority", "2")
    # The document: step place and goal marking.
    page.mouse.click(*canvas_point(page, 700, 500))
    page.get_by_test_id("prop-step-place").select_option("start")
    fill(page, "prop-goal", "p2:1")
    save_and_wait(page, 1)

    stored = service.api("GET", f"/api/nets/{page.evaluate('window.rtm.netId')}")["document"]
    places = {p["id"]: p for p in stored["net"]["places"]}
    assert places["start"] == {
        "id": "start",
        "name": "",
        "initial_tokens": 1,
        "capacity": 2,
        "role": "control",
    }
    assert places["p2"]["role"] == "primitive_task"
    it = stored["interpretation"]
    (task,) = it["primitive_tasks"]
    assert [(a["name"], a["cost"], a["reliability"]) for a in task["actions"]] == [
        ("grip", 2.5, 0.9),
        ("suck", 0.0, 0.7),
    ]
    assert task["actions"][0]["mean_duration_s"] == 4 and task["actions"][0]["location"] == "puma"
    assert task["success_transitions"] == ["t2"] and task["error_transitions"] == ["t3"]
    assert task["required_reliability"] == 0.8
    assert it["hidden"] == ["p2"] and it["conditions"] == {"t2": "done"}
    assert it["step_place"] == "start" and it["goal_marking"] == {"p2": 1}
    assert stored["timing"]["places"] == {"p2": {"rate_per_s": 0.5}}
    assert stored["timing"]["transitions"] == {
        "t2": {
            "kind": "timed",
            "rate_per_s": 2.0,
            "server": "infinite",
            "weight": None,
            "priority": 1,
        },
        "t3": {
            "kind": "immediate",
            "rate_per_s": None,
            "server": "single",
            "weight": 3.0,
            "priority": 2,
        },
    }
    # The arcs followed the rename of p1.
    assert {a["id"] for a in stored["net"]["arcs"]} == {"start->t1", "t1->p2", "p2->t2", "p2->t3"}


def test_pan_by_space_drag_middle_drag_and_alt_drag_leaves_the_net_alone(page, service):
    open_editor(page, service)
    draw_chain(page)
    doc = page.evaluate("window.rtm.doc")
    steps = undo_steps(page)
    p1 = centre(node(page, "p1").locator(".shape").bounding_box())
    page.mouse.move(*canvas_point(page, 600, 450))
    page.keyboard.down(" ")
    drag(page, canvas_point(page, 600, 450), canvas_point(page, 650, 420))
    page.keyboard.up(" ")
    page.mouse.move(*canvas_point(page, 600, 450))
    page.mouse.down(button="middle")
    page.mouse.move(*canvas_point(page, 620, 470), steps=4)
    page.mouse.up(button="middle")
    page.keyboard.down("Alt")
    drag(page, canvas_point(page, 600, 450), canvas_point(page, 590, 450))
    page.keyboard.up("Alt")
    # The three pans add up: (50, -30) + (20, 20) + (-10, 0).
    after = centre(node(page, "p1").locator(".shape").bounding_box())
    assert abs(after[0] - p1[0] - 60) < 1 and abs(after[1] - p1[1] + 10) < 1
    assert page.evaluate("window.rtm.view") == {"k": 1, "x": 60, "y": -10}
    assert page.evaluate("window.rtm.doc") == doc and undo_steps(page) == steps


def test_import_json_keeps_its_layout_and_an_exported_pnml_imports_back(page, service):
    path = ROOT / "nets" / "examples" / "mutex.json"
    source = json.loads(path.read_text(encoding="utf-8"))
    open_editor(page, service)
    page.get_by_test_id("import-file").set_input_files(str(path))
    page.wait_for_selector('[data-testid="canvas"] [data-kind="place"]')
    doc = page.evaluate("window.rtm.doc")
    assert [p["id"] for p in doc["net"]["places"]] == [p["id"] for p in source["net"]["places"]]
    assert len(doc["net"]["arcs"]) == len(source["net"]["arcs"])
    # Positions were given, so no automatic layout replaced them.
    assert {k: (v["x"], v["y"]) for k, v in doc["layout"]["nodes"].items()} == {
        k: (v["x"], v["y"]) for k, v in source["layout"]["nodes"].items()
    }
    with page.expect_download() as d:
        page.get_by_test_id("btn-export-pnml").click()
    pnml = d.value.path()
    page.get_by_test_id("btn-new").click()
    page.wait_for_function("window.rtm.doc.net.places.length === 0")
    page.get_by_test_id("import-file").set_input_files(str(pnml))
    page.wait_for_function(f"window.rtm.doc.net.places.length === {len(source['net']['places'])}")
    again = page.evaluate("window.rtm.doc")
    assert again["net"] == doc["net"] and again["interpretation"] == doc["interpretation"]
    assert again["layout"]["nodes"] == doc["layout"]["nodes"]


def test_the_other_keys_of_the_help_table(page, service):
    open_editor(page, service)
    draw_chain(page)
    node(page, "p1").click()
    for key, tokens in (("+", "1"), ("+", "2"), ("-", "1")):
        page.keyboard.press(key)
        assert node(page, "p1").get_attribute("data-tokens") == tokens
    page.keyboard.press("Shift+ArrowRight")
    assert page.evaluate("window.rtm.doc.layout.nodes.p1") == {"x": 201, "y": 200}
    grid = page.locator('[data-testid="canvas"] rect.grid')
    page.keyboard.press("g")
    assert grid.evaluate("e => getComputedStyle(e).display") == "none"
    page.keyboard.press("g")
    assert grid.evaluate("e => getComputedStyle(e).display") != "none"
    # Escape drops an arc being drawn and the selection.
    page.get_by_test_id("tool-arc").click()
    node(page, "p2").click()
    page.keyboard.press("Escape")
    assert page.evaluate("window.rtm.gestures.pendingArc") is None
    assert page.evaluate("window.rtm.selection.size") == 0
    page.keyboard.press("v")
    # Ctrl+X cuts (p2 and its arc go), Ctrl+V puts a copy back; Ctrl+S saves.
    node(page, "p2").click()
    page.keyboard.press("Control+x")
    assert node(page, "p2").count() == 0
    assert page.evaluate("window.rtm.doc.net.arcs.map((a) => a.id)") == ["p1->t1"]
    page.keyboard.press("Control+v")
    assert node(page, "p2").count() == 1
    page.keyboard.press("Control+s")
    page.wait_for_selector('[data-testid="net-title"]:has-text("revision 1")')
    page.keyboard.press("Delete")
    assert node(page, "p2").count() == 0

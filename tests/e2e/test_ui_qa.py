"""Defects found by a QA pass through the editor and monitor as a user, each
pinned by the test that failed before its fix: what the analysis panel
shows (no stray text, no overlapping labels, charts inside the panel,
counts as counts) and what the monitor shows after a reload."""

from __future__ import annotations

import copy
import re
from pathlib import Path

from tests.e2e.conftest import analyze, canvas_point, open_editor, reference, run_form
from tests.e2e.test_quantitative import ONE_TASK

PUMA = "#net=puma_pick_and_place"
POSITION = re.compile(r'<position x="([-0-9.e]+)" y="([-0-9.e]+)"')


def open_puma(page, service):
    open_editor(page, service, PUMA)
    page.wait_for_selector('[data-testid="canvas"] [data-id="locate"]')


def run_puma_to_its_end(page, service):
    """The Puma demo run from the editor (simulated, time scale 0.1) until it finished."""
    open_puma(page, service)
    run_form(page, "0.1")
    page.get_by_test_id("btn-run").click()
    page.wait_for_selector('[data-testid="run-state"][data-state="finished"]', timeout=60_000)


def stray_text(page) -> list[str]:
    """Bare text nodes right under the result box (a null appended to the DOM becomes "null")."""
    return page.evaluate(
        """() => [...document.querySelector('[data-testid=analysis-result]').childNodes]
              .filter((n) => n.nodeType === Node.TEXT_NODE && n.textContent.trim())
              .map((n) => n.textContent)"""
    )


def test_qualitative_report_shows_no_null_text(page, service):
    # The Puma net has no dead transition: the "dead transitions" line is absent,
    # and it used to be appended as the text "null" under the figures.
    open_puma(page, service)
    analyze(page, "qualitative")
    assert page.evaluate("window.rtm.analysis.result.result.transition_liveness")
    assert stray_text(page) == []
    assert "null" not in page.get_by_test_id("analysis-result").inner_text().split()


def boxes_overlap(a, b) -> bool:
    return (
        a["x"] < b["x"] + b["width"]
        and b["x"] < a["x"] + a["width"]
        and a["y"] < b["y"] + b["height"]
        and b["y"] < a["y"] + a["height"]
    )


def test_coverability_tree_edge_labels_do_not_overlap(page, service):
    # Sibling edges (t_recovered / t_recover_retry under node 3) had their
    # transition names printed over each other.
    open_puma(page, service)
    analyze(page, "coverability")
    labels = page.evaluate(
        """() => [...document.querySelectorAll('[data-testid=coverability-tree] .cov-via')]
              .filter((t) => t.textContent)
              .map((t) => { const b = t.getBBox(); return {text: t.textContent, x: b.x, y: b.y, width: b.width, height: b.height}; })"""
    )
    nodes = page.evaluate("window.rtm.analysis.result.result.nodes.length")
    assert len(labels) == nodes - 1  # one label per edge of the tree
    clashes = [
        (a["text"], b["text"])
        for i, a in enumerate(labels)
        for b in labels[i + 1 :]
        if boxes_overlap(a, b)
    ]
    assert clashes == []


def inside_panel(page, selector: str) -> list[dict]:
    """Charts whose box pokes out of the analysis box (the side panel clips them: contain: content)."""
    return page.evaluate(
        """(sel) => { const out = document.querySelector('[data-testid=analysis-result]').getBoundingClientRect();
              return [...document.querySelectorAll(sel)].map((e) => { const b = e.getBoundingClientRect();
                return {id: e.dataset.testid, left: b.left, right: b.right, panel: [out.left, out.right]}; })
                .filter((b) => b.left < b.panel[0] - 0.5 || b.right > b.panel[1] + 0.5); }""",
        selector,
    )


def test_charts_fit_in_the_side_panel(page, service):
    # The charts were drawn 420 px wide in a side panel of 380 px: the end of
    # the time axis and the third legend entry were cut off.
    open_puma(page, service)
    analyze(page, "reliability")
    assert page.get_by_test_id("distribution-chart").count() == 1
    assert inside_panel(page, '[data-testid="distribution-chart"]') == []
    # The last tick of the time axis is visible, inside the panel.
    last_tick = page.evaluate(
        """() => { const ts = [...document.querySelectorAll('[data-testid=distribution-chart] .tick-label')];
              const out = document.querySelector('[data-testid=analysis-result]').getBoundingClientRect();
              return ts.map((t) => t.getBoundingClientRect()).every((b) => b.right <= out.right + 0.5); }"""
    )
    assert last_tick
    analyze(page, "learn", '{"episodes": 40}')
    charts = page.locator('[data-testid^="learning-"]')
    assert charts.count() >= 2
    assert inside_panel(page, '[data-testid^="learning-"]') == []


def test_chart_legend_entries_do_not_overlap(page, service):
    # The legend had three slots in one row: a fourth series was written over
    # the first, and a long action name ran into its neighbour's entry.
    doc = copy.deepcopy(ONE_TASK)
    names = ["grip_soft", "grip_firm_with_the_long_fingers", "g3", "grip_vacuum", "grip_magnet"]
    doc["interpretation"]["primitive_tasks"][0]["actions"] = [
        {"name": n, "reliability": 0.5 + 0.1 * i, "cost": 1 + i} for i, n in enumerate(names)
    ]
    net = service.api("POST", "/api/nets", doc)["id"]
    open_editor(page, service, f"#net={net}")
    page.wait_for_selector('[data-testid="canvas"] [data-id="work"]')
    analyze(page, "learn", '{"episodes": 30}')
    chart = page.get_by_test_id("learning-probabilities-work")
    assert chart.locator("path.series").count() == len(names)
    entries = page.evaluate(
        """() => { const svg = document.querySelector('[data-testid=learning-probabilities-work]');
              const box = svg.getBoundingClientRect();
              return [...svg.querySelectorAll('text.legend')].map((t) => { const r = t.previousElementSibling.getBoundingClientRect(); const b = t.getBoundingClientRect();
                return {text: t.textContent, x: r.left, y: Math.min(r.top, b.top), width: b.right - r.left, height: Math.max(r.bottom, b.bottom) - Math.min(r.top, b.top), inside: b.right <= box.right + 0.5 && b.bottom <= box.bottom + 0.5}; }); }"""
    )
    assert sorted(e["text"] for e in entries) == sorted(names)
    assert all(e["inside"] for e in entries), entries
    clashes = [
        (a["text"], b["text"])
        for i, a in enumerate(entries)
        for b in entries[i + 1 :]
        if boxes_overlap(a, b)
    ]
    assert clashes == []


def test_counts_are_shown_as_whole_numbers(page, service):
    # "tangible markings 8.0000": a count printed like a probability.
    open_puma(page, service)
    analyze(page, "reliability")
    result = page.evaluate("window.rtm.analysis.result.result")
    shown = page.locator(
        '[data-testid="reliability-figures"] [data-figure="tangible markings"] td'
    ).inner_text()
    assert isinstance(result["tangible_markings"], int)
    assert shown == str(result["tangible_markings"])
    # The probabilities keep their four decimals, equal to the service's to 5e-5.
    p = page.locator('[data-testid="reliability-figures"] [data-figure="P(success)"] td')
    assert abs(float(p.inner_text()) - result["p_success"]) <= 5e-5


def test_reload_during_a_run_shows_the_runs_own_options(page, service):
    # After a reload the monitor attached to the run but its form showed the
    # defaults ("task servers", time scale 1), not how the run was started.
    open_puma(page, service)
    run_form(page, "0.2")
    page.get_by_test_id("btn-run").click()
    page.wait_for_selector('[data-testid="connection-status"][data-state="open"]')
    run_id = page.evaluate("window.rtm.monitor.runId")
    page.reload()
    page.wait_for_selector('[data-testid="connection-status"][data-state="open"]')
    assert page.evaluate("window.rtm.monitor.runId") == run_id
    options = service.api("GET", f"/api/runs/{run_id}")["options"]
    assert options["backend"] == "simulated"
    assert page.get_by_test_id("run-backend").input_value() == options["backend"]
    assert float(page.get_by_test_id("run-time-scale").input_value()) == options["time_scale"]
    # Let it end on its own (Stop would race the end of a fast run).
    page.wait_for_selector('[data-testid="run-state"][data-state="finished"]', timeout=60_000)


def test_the_properties_panel_is_read_only_in_the_monitor(page, service):
    # In the monitor the fields of the net stayed editable: typing 5 into
    # Tokens changed the document's initial marking (title "*") while Undo and
    # Save are off in the monitor, next to "In this run: 1 token(s)".
    run_puma_to_its_end(page, service)
    before = page.evaluate("JSON.stringify(window.rtm.doc)")
    for element, fields in (
        ("done", ["prop-id", "prop-name", "prop-tokens", "prop-capacity", "prop-role"]),
        ("t_at_object", ["prop-id", "prop-name", "prop-condition", "prop-timing-kind"]),
    ):
        page.locator(f'[data-testid="canvas"] [data-id="{element}"]').click()
        panel = page.get_by_test_id("properties")
        for f in fields:
            box = panel.get_by_test_id(f)
            assert box.count() == 1, f
            assert box.is_disabled(), f"{element} {f} is editable in the monitor"
        # The run's own controls stay usable.
        assert panel.get_by_test_id("prop-breakpoint").is_enabled()
    # The keyboard edits are off too (Delete, + tokens).
    page.keyboard.press("+")
    page.keyboard.press("Delete")
    assert page.evaluate("JSON.stringify(window.rtm.doc)") == before
    assert not page.get_by_test_id("net-title").inner_text().endswith("*")


def test_a_finished_run_offers_no_token_change(page, service):
    # A click on a control place of a finished run opened the token dialog;
    # only after typing a reason and pressing Insert did the service refuse (409).
    run_puma_to_its_end(page, service)
    run_id = page.evaluate("window.rtm.monitor.runId")
    page.locator('[data-testid="canvas"] [data-id="start"]').click()
    info = page.get_by_test_id("msg-info")
    info.wait_for()
    assert page.get_by_test_id("token-dialog").count() == 0
    assert run_id in info.inner_text() and "finished" in info.inner_text()
    # The panel's insert / remove buttons are off for it too.
    assert page.get_by_test_id("prop-token-insert").is_disabled()
    assert page.get_by_test_id("prop-token-remove").is_disabled()


def test_a_series_of_runs_goes_on_after_a_reload(page, service):
    # runs 3, then a reload during the first run: the monitor attached to the
    # running run but forgot the series, so the runs 2 and 3 never started.
    net = "puma_pick_and_place"
    before = {r["id"] for r in service.api("GET", f"/api/runs?net_id={net}")}
    open_puma(page, service)
    run_form(page, "0.5")
    page.get_by_test_id("run-repeat").fill("3")
    page.get_by_test_id("btn-run").click()
    page.wait_for_selector('[data-testid="run-series"]:has-text("of 3")')
    page.reload()
    page.wait_for_selector('[data-testid="connection-status"][data-state="open"]')
    page.wait_for_selector('[data-testid="run-series"][data-state="done"]', timeout=120_000)
    assert page.get_by_test_id("run-series").inner_text() == "series of 3 runs done"
    new = [r for r in service.api("GET", f"/api/runs?net_id={net}") if r["id"] not in before]
    # Whatever the moment of the reload, three runs of the series finished.
    assert sum(r["state"] == "finished" for r in new) == 3, new


def test_task_strings_of_a_net_without_primitive_tasks(page, service):
    # WoPeD's unbounded mailbox has no primitive task: its 1970 task strings are
    # all empty and were all shown as blank rows, every one starred optimal.
    open_editor(page, service)
    page.get_by_test_id("import-file").set_input_files(
        str(reference("woped", "MailboxUnbounded.pnml"))
    )
    page.wait_for_selector('[data-testid="net-title"]:has-text("revision")')
    analyze(page, "evaluate")
    result = page.evaluate("window.rtm.analysis.result.result")
    assert result["strings"] and all(s["string"] == "" for s in result["strings"])
    rows = page.locator('[data-testid="task-strings"] tr[data-string]')
    assert page.locator('[data-testid="task-strings"] tr.optimal').count() == 1
    assert rows.first.locator("td").first.inner_text().startswith("(no primitive task)")
    assert "cycle bound" in page.get_by_test_id("task-strings-legend").inner_text()


def test_a_net_laid_out_on_opening_has_no_unsaved_edits(page, service):
    # A PNML file without positions was laid out by an undoable edit, so right
    # after the import the title said "*" and the next import (or leaving the
    # page) asked to discard "unsaved edits" the user never made.
    open_editor(page, service)
    page.get_by_test_id("import-file").set_input_files(
        str(reference("mcc", "Philosophers-PT-000005.pnml"))
    )
    page.wait_for_selector('[data-testid="net-title"]:has-text("revision 1")')
    layout = page.evaluate("window.rtm.doc.layout.nodes")
    assert len({(p["x"], p["y"]) for p in layout.values()}) == len(layout) > 1  # laid out
    assert not page.get_by_test_id("net-title").inner_text().endswith("*")
    assert page.evaluate("window.rtm.stack.isDirty()") is False
    # The next import opens at once, without the discard dialog.
    page.get_by_test_id("import-file").set_input_files(
        str(reference("mcc", "Philosophers-PT-000010.pnml"))
    )
    page.wait_for_selector('[data-testid="net-title"]:has-text("Philosophers-PT-000010")')
    assert page.locator("dialog[open]").count() == 0
    # Opening the stored net again gives the same picture (the layout is deterministic).
    first = page.evaluate("window.rtm.doc.layout.nodes")
    page.reload()
    page.wait_for_selector('[data-testid="canvas"] [data-kind="place"]')
    assert page.evaluate("window.rtm.doc.layout.nodes") == first
    # An export of it carries the positions shown (written here: the service has none).
    with page.expect_download() as dl:
        page.get_by_test_id("btn-export-pnml").click()
    text = Path(dl.value.path()).read_text()
    shown = {(round(p["x"]), round(p["y"])) for p in first.values()}
    written = {(round(float(x)), round(float(y))) for x, y in POSITION.findall(text)}
    assert written == shown  # the file of the mcc has them all at (100, 100)


def test_ctrl_s_in_a_field_saves_what_was_typed(page, service):
    # Ctrl+S was ignored while a field had the focus (the browser's own "save
    # page" took it) and the typed text was not yet applied.
    open_editor(page, service)
    page.get_by_test_id("tool-place").click()
    page.mouse.click(*canvas_point(page, 200, 200))
    page.get_by_test_id("tool-select").click()
    page.locator('[data-testid="canvas"] [data-id="p1"]').click()
    page.get_by_test_id("prop-name").fill("typed, not yet applied")
    page.keyboard.press("Control+s")
    page.wait_for_selector('[data-testid="net-title"]:has-text("revision 1")')
    net_id = page.evaluate("window.rtm.netId")
    stored = service.api("GET", f"/api/nets/{net_id}")["document"]["net"]["places"]
    assert [p["name"] for p in stored] == ["typed, not yet applied"]
    assert not page.get_by_test_id("net-title").inner_text().endswith("*")


def test_an_edit_after_showing_a_tree_marking_shows_the_initial_marking(page, service):
    # After a click on a coverability node the canvas showed that node's
    # marking; setting start's initial tokens to 3 then left it showing 0.
    open_puma(page, service)
    analyze(page, "coverability")
    page.get_by_test_id("cov-node-1").click()
    start = page.locator('[data-testid="canvas"] [data-id="start"]')
    assert start.get_attribute("data-tokens") == "0"  # node 1: after t_start
    start.click()
    page.get_by_test_id("prop-tokens").fill("3")
    page.get_by_test_id("prop-tokens").press("Enter")
    assert (
        page.evaluate("window.rtm.doc.net.places.find((p) => p.id === 'start').initial_tokens") == 3
    )
    assert start.get_attribute("data-tokens") == "3"
    # Every place shows its initial marking again.
    for p in page.evaluate("window.rtm.doc.net.places"):
        shown = page.locator(f'[data-testid="canvas"] [data-id="{p["id"]}"]')
        assert shown.get_attribute("data-tokens") == str(p["initial_tokens"]), p["id"]


def test_a_net_with_a_non_exclusive_conflict_runs_with_the_priority_order(page, service):
    # The service refuses such a run unless it is told to accept the declared
    # priority order, and says so, but the monitor had no way to tell it.
    page.console_watch.allow("422 (Unprocessable Entity)")  # the first, refused run
    open_editor(page, service, "#net=mutex")
    page.wait_for_selector('[data-testid="canvas"] [data-id="mutex"]')
    run_form(page)
    page.get_by_test_id("btn-run").click()
    error = page.get_by_test_id("msg-error")
    error.wait_for()
    assert "priority order" in error.inner_text()
    assert page.evaluate("window.rtm.monitor.runId") is None
    page.get_by_test_id("run-accept-priority").check()
    page.get_by_test_id("btn-run").click()
    page.wait_for_selector('[data-testid="connection-status"][data-state="open"]')
    run_id = page.evaluate("window.rtm.monitor.runId")
    options = service.api("GET", f"/api/runs/{run_id}")["options"]
    assert options["accept_priority"] is True
    page.wait_for_function(
        "() => ['running', 'finished'].includes(document.querySelector('[data-testid=run-state]').dataset.state)"
    )
    # Reloaded, the form shows the run's choice.
    page.reload()
    page.wait_for_selector('[data-testid="connection-status"][data-state="open"]')
    assert page.get_by_test_id("run-accept-priority").is_checked()


def test_fit_shows_all_of_a_large_imported_net(page, service):
    # NeoElection-PT-2 (438 places, 357 transitions) laid out is taller than
    # 20 canvases: Fit stopped at zoom 0.05 with most of the net outside.
    open_editor(page, service)
    page.get_by_test_id("import-file").set_input_files(
        str(reference("mcc", "NeoElection-PT-2.pnml"))
    )
    page.wait_for_selector('[data-testid="net-title"]:has-text("revision 1")', timeout=60_000)
    page.get_by_test_id("btn-fit").click()
    outside = page.evaluate(
        """() => { const c = document.querySelector('[data-testid=canvas]').getBoundingClientRect();
              return [...document.querySelectorAll('[data-testid=canvas] [data-kind=place], [data-testid=canvas] [data-kind=transition]')]
                .map((g) => [g.dataset.id, g.getBoundingClientRect()])
                .filter(([, r]) => r.left < c.left - 1 || r.right > c.right + 1 || r.top < c.top - 1 || r.bottom > c.bottom + 1)
                .map(([id]) => id); }"""
    )
    drawn = page.locator('[data-testid="canvas"] [data-kind="place"]').count()
    assert drawn == 438
    assert outside == []
    # Zooming out from there does not jump back in.
    k = page.evaluate("window.rtm.view.k")
    page.get_by_test_id("btn-zoom-out").click()
    assert page.evaluate("window.rtm.view.k") <= k


def test_a_refused_import_names_the_file(page, service, tmp_path):
    # "body: Content-Type says XML but the body does not start with '<'": the
    # user sent no Content-Type and was not told which file was refused.
    page.console_watch.allow("422 (Unprocessable Entity)")
    bad = tmp_path / "notes.pnml"
    bad.write_text("hello")
    broken = tmp_path / "broken.json"
    broken.write_text(
        '{"format": "rtm-net", "version": 1, "net": {"places": [{"id": "p"}],'
        ' "arcs": [{"source": "p", "target": "nope"}]}}'
    )
    open_editor(page, service)
    for f, problem in ((bad, "does not start with"), (broken, "nope")):
        page.evaluate(
            "document.querySelectorAll('[data-testid=messages] .msg').forEach((e) => e.remove())"
        )
        page.get_by_test_id("import-file").set_input_files(str(f))
        error = page.get_by_test_id("msg-error")
        error.wait_for()
        assert error.inner_text().startswith(f"{f.name}: ") and problem in error.inner_text()
    assert page.evaluate("window.rtm.netId") is None  # nothing was opened

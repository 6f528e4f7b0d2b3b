"""The conformance heat map in the editor: the net's own runs replay with
fitness 1 and leave the canvas cold; an uploaded XES log that skips a firing
marks the places and the transition where replay failed (the figures are the
service's, checked against the API's answer)."""

from __future__ import annotations

import re
import time
import urllib.request

from tests.e2e.conftest import node, open_editor
from tests.export.helpers import reliable_pick_place


def _finished_run(service, net_id: str) -> str:
    run = service.api(
        "POST", "/api/runs", {"net_id": net_id, "backend": "simulated", "time_scale": 0.0}
    )
    service.api("POST", f"/api/runs/{run['id']}/start")
    deadline = time.monotonic() + 30
    while service.api("GET", f"/api/runs/{run['id']}")["state"] in ("created", "running"):
        assert time.monotonic() < deadline, "the simulated run did not finish"
        time.sleep(0.05)
    return run["id"]


def test_the_heat_map_shows_where_replay_failed(page, service, tmp_path):
    doc = reliable_pick_place()
    ids = ["ready", "t_start", "locate", "t_located", "grasp", "t_grasped", "done"]
    doc["layout"] = {"nodes": {n: {"x": 80 + 90 * i, "y": 140} for i, n in enumerate(ids)}}
    doc["layout"]["nodes"].update({"t_grasp_error": {"x": 440, "y": 260}, "home": {"x": 300, "y": 260}, "t_homed": {"x": 170, "y": 260}})  # fmt: skip
    net = service.api("POST", "/api/nets", doc)["id"]
    run_id = _finished_run(service, net)
    with urllib.request.urlopen(f"{service.url}/api/runs/{run_id}/export?format=xes") as r:
        xes = r.read().decode()
    edited = re.sub(r'    <event><string key="concept:name" value="t_located"/>.*\n', "", xes)
    log = tmp_path / "edited.xes"
    log.write_text(edited, encoding="utf-8")
    expected = service.api("POST", f"/api/nets/{net}/analysis/conformance", {"xes": edited})

    open_editor(page, service, f"#net={net}")
    page.wait_for_selector('[data-testid="canvas"] [data-id="grasp"]')
    page.locator("details:has([data-testid=conformance]) > summary").click()
    page.get_by_test_id("btn-conformance-runs").click()
    page.wait_for_selector('[data-testid="conformance-fitness"]:has-text("fitness 1.0000")')
    assert page.locator('[data-testid="canvas"] [class*="heat-"]').count() == 0

    page.get_by_test_id("conformance-file").set_input_files(str(log))
    fitness = f"fitness {expected['fitness']:.4f} over 1 trace(s), 0 fitting"
    page.wait_for_selector(f'[data-testid="conformance-fitness"]:has-text("{fitness}")')
    assert set(expected["failing_places"]) == {"grasp", "locate"}
    # one missing token in grasp, one left in locate, one forced firing: all equally hot
    for hot in ("grasp", "locate", *expected["failing_transitions"]):
        assert "heat-4" in node(page, hot).get_attribute("class").split(), hot
    for cold in ("ready", "done", "home", "t_start"):
        assert "heat" not in node(page, cold).get_attribute("class"), cold
    assert "grasp (1 missing, 0 left)" in page.get_by_test_id("conformance-places").inner_text()
    page.get_by_test_id("btn-conformance-clear").click()
    assert page.locator('[data-testid="canvas"] [class*="heat-"]').count() == 0

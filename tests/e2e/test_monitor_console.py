"""The monitor as a robot-task console, in chromium against its own service:
the run timeline, the replay slider, a series that goes on with the page
closed, the run history (paged, through a reload and a restart), the
task-server health panel, and the stale-state defects (another net's runs
after New, the run's token count, the token dialog of an ended run, Run
after a run ended, error toasts that never expired)."""

from __future__ import annotations

import time

import pytest

from tests.conftest import net_doc, task
from tests.e2e.conftest import Service, node, open_editor, run_form

# One primitive task with two alternatives; an unsuccessful grip retries.
GRIP = net_doc(
    "idle>go>grip>ok>held grip>ko>idle",
    name="grip console",
    as_file=True,
    marking={"idle": 1},
    tasks=[
        task(
            "grip",
            {"name": "grip_soft", "reliability": 0.5, "cost": 1.0, "mean_duration_s": 0.2},
            {"name": "grip_firm", "reliability": 0.9, "cost": 2.0, "mean_duration_s": 0.3},
            ok=["ok"],
            fail=["ko"],
        )
    ],
    interpretation={"goal_marking": {"held": 1}},
    at="idle 80 120, go 200 120, grip 320 120, ok 440 80, ko 440 200, held 560 80",
)

OPERATOR = net_doc(
    "c>t>p w>t_w>end",
    name="operator console",
    as_file=True,
    marking={"w": 1},
    roles={"c": "control"},
    # a long action keeps the run going while the operator works
    tasks=[task("w", {"name": "hold", "reliability": 1.0, "mean_duration_s": 120}, ok=["t_w"])],
    at="c 100 150, t 250 150, p 400 150, w 100 300, t_w 250 300, end 400 300",
)


@pytest.fixture(scope="module")
def console(tmp_path_factory: pytest.TempPathFactory):
    svc = Service(tmp_path_factory.mktemp("console") / "data")
    svc.start()
    yield svc
    svc.stop()


def wait_api(fn, what: str, timeout: float = 60.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = fn()
        if got:
            return got
        time.sleep(0.1)
    pytest.fail(f"timed out waiting for {what}")


def finished_run(svc: Service, net_id: str, **options) -> str:
    run = svc.api("POST", "/api/runs", {"net_id": net_id, "backend": "simulated", **options})
    svc.api("POST", f"/api/runs/{run['id']}/start")
    wait_api(lambda: svc.api("GET", f"/api/runs/{run['id']}")["state"] == "finished", "the run")
    return run["id"]


def test_the_timeline_draws_each_action_from_dispatch_to_finish_and_a_click_shows_its_records(
    page, console
):
    net = console.api("POST", "/api/nets", GRIP)["id"]
    run = console.api("POST", "/api/runs", {"net_id": net, "backend": "simulated", "seed": 4})
    console.api("POST", f"/api/runs/{run['id']}/start")
    console.api("POST", f"/api/runs/{run['id']}/pause", {"reason": "look"})
    console.api("POST", f"/api/runs/{run['id']}/resume", {"reason": "go on"})
    open_editor(page, console, f"#net={net}&run={run['id']}")  # live: attached while it runs
    page.wait_for_selector('[data-testid="run-state"][data-state="finished"]', timeout=60_000)
    records = console.api("GET", f"/api/runs/{run['id']}/records?limit=10000")
    dispatched = [r for r in records if r["type"] == "dispatched"]
    outcome = {r["request_id"]: r["status"] for r in records if r["type"] == "action_finished"}
    tl = page.get_by_test_id("run-timeline")
    page.wait_for_selector(
        f'[data-testid="run-timeline"][data-bars="{len(dispatched)}"][data-running="0"]'
    )
    bars = tl.locator("rect.tl-bar").evaluate_all(
        "(els) => els.map((e) => [e.dataset.id, e.dataset.action, e.dataset.outcome, e.dataset.lane])"
    )
    assert bars == [
        [d["request_id"], d["action"], outcome[d["request_id"]], "local"] for d in dispatched
    ]
    # the pause and the resume are marks on the operator lane
    kinds = tl.locator("rect.tl-mark").evaluate_all("(els) => els.map((e) => e.dataset.kind)")
    assert kinds[:2] == ["paused", "resumed"]
    assert tl.locator('text.tl-lane[data-lane="operator"]').count() == 1
    # a click on a bar lists its records: dispatched ... action_finished
    first = dispatched[0]["request_id"]
    tl.locator(f'rect.tl-bar[data-id="{first}"]').click()
    shown = page.locator('[data-testid="timeline-records"] li').evaluate_all(
        "(els) => els.map((e) => Number(e.dataset.seq))"
    )
    assert shown == [r["seq"] for r in records if r.get("request_id") == first]
    assert page.locator(f'[data-testid="timeline-records"] [data-request="{first}"]').count() == 1


def test_the_replay_slider_paints_the_marking_after_record_k_and_plays(page, console):
    net = console.api("POST", "/api/nets", GRIP)["id"]
    run_id = finished_run(console, net, time_scale=0, seed=2)
    last = console.api("GET", f"/api/runs/{run_id}")["last_seq"]
    open_editor(page, console, f"#net={net}&run={run_id}")
    slider = page.get_by_test_id("replay-slider")
    slider.wait_for()
    assert slider.get_attribute("max") == str(last)
    for k in (1, 3, last - 1):
        slider.evaluate("(el, k) => { el.value = k; el.dispatchEvent(new Event('input')); }", k)
        page.wait_for_selector(f'[data-testid="replay"][data-seq="{k}"]')
        want = console.api("GET", f"/api/runs/{run_id}/marking?seq={k}")["marking"]
        for place in ("idle", "grip", "held"):
            got = node(page, place).get_attribute("data-tokens")
            assert int(got) == want.get(place, 0), (k, place)
    page.get_by_test_id("replay-speed").select_option("100")
    slider.evaluate("(el) => { el.value = 1; el.dispatchEvent(new Event('input')); }")
    page.get_by_test_id("replay-play").click()
    page.wait_for_selector(f'[data-testid="replay"][data-seq="{last}"]')
    page.wait_for_selector('[data-testid="replay-play"][aria-pressed="false"]')
    assert node(page, "held").get_attribute("data-tokens") == "1"


def test_a_series_goes_on_with_the_page_closed_and_the_reopened_page_follows_it(page, console):
    net = console.api("POST", "/api/nets", GRIP)["id"]
    first = page.context.new_page()
    open_editor(first, console, f"#net={net}")
    run_form(first, "4")  # about 1-2 s a run
    first.get_by_test_id("run-repeat").fill("6")
    first.get_by_test_id("btn-run").click()
    first.wait_for_selector('[data-testid="run-series"]:has-text("run 2 of 6")', timeout=60_000)
    (series,) = console.api("GET", f"/api/series?net_id={net}")
    at_close = len(series["run_list"])
    first.close()  # the tab is gone: nothing in a browser holds the series
    wait_api(
        lambda: len(console.api("GET", f"/api/series/{series['id']}")["run_list"]) > at_close,
        "the series to go on without the page",
    )
    view = console.api("GET", f"/api/series/{series['id']}")
    assert view["state"] == "running", view  # reopened mid-series
    open_editor(page, console, f"#net={net}")
    page.wait_for_selector('[data-testid="run-series"][data-state="running"]')
    page.wait_for_selector('[data-testid="run-series"][data-state="done"]', timeout=90_000)
    assert page.get_by_test_id("run-series").inner_text() == "series of 6 runs done"
    view = console.api("GET", f"/api/series/{series['id']}")
    assert view["state"] == "finished"
    assert [r["state"] for r in view["run_list"]] == ["finished"] * 6
    # the reopened page followed the series to its last run
    page.wait_for_function("(id) => window.rtm.monitor.runId === id", arg=view["current"])


def test_the_run_history_is_paged_and_survives_a_reload_and_a_restart(page, console):
    page.console_watch.allow("ERR_CONNECTION_REFUSED")  # the sockets while the service restarts
    page.console_watch.allow("WebSocket")
    net = console.api("POST", "/api/nets", OPERATOR)["id"]
    ids = []
    for _ in range(12):
        run = console.api("POST", "/api/runs", {"net_id": net, "backend": "simulated"})
        ids.append(run["id"])
    open_editor(page, console, f"#net={net}")
    history = page.get_by_test_id("run-history")
    page.wait_for_selector('[data-testid="run-history"][data-count="12"]')
    assert page.get_by_test_id("run-history-page").inner_text() == "page 1 of 2 (12 runs)"
    assert history.locator("li[data-run]").count() == 10
    page.get_by_test_id("run-history-next").click()
    assert history.locator("li[data-run]").count() == 2
    page.reload()
    page.wait_for_selector('[data-testid="run-history"][data-count="12"]')
    console.stop()
    console.start()
    page.reload()
    page.wait_for_selector('[data-testid="run-history"][data-count="12"]')
    shown = history.locator("li[data-run]").evaluate_all("(els) => els.map((e) => e.dataset.run)")
    assert shown == list(reversed(ids))[:10]  # newest first
    page.get_by_test_id("run-history-next").click()
    history.locator(f'li[data-run="{ids[0]}"] button').click()
    page.wait_for_function("(id) => window.rtm.monitor.runId === id", arg=ids[0])


def test_new_drops_the_other_nets_runs_learning_and_log(page, console):
    net = console.api("POST", "/api/nets", GRIP)["id"]
    run_id = finished_run(console, net, time_scale=0)
    open_editor(page, console, f"#net={net}&run={run_id}")
    page.wait_for_selector('[data-testid="run-history"][data-count="1"]')
    page.wait_for_selector('[data-testid="learned-probabilities"] [data-task="grip"]')
    page.wait_for_selector('[data-testid="record-log"] li')
    # the follow list says how the run ended, not "created"
    option = page.locator(f'[data-testid="run-list"] option[value="{run_id}"]')
    assert option.get_attribute("data-state") == "finished"
    page.get_by_test_id("btn-edit").click()
    page.get_by_test_id("btn-new").click()
    page.wait_for_selector('[data-testid="run-history"][data-count="0"]')
    assert page.locator('[data-testid="learned-probabilities"] [data-task]').count() == 0
    assert page.locator('[data-testid="record-log"] li').count() == 0
    assert page.locator('[data-testid="run-timeline"] rect.tl-bar').count() == 0


def test_token_count_follows_the_run_the_dialog_closes_when_it_ends_and_run_runs_again(
    page, console
):
    net = console.api("POST", "/api/nets", OPERATOR)["id"]
    open_editor(page, console, f"#net={net}")
    run_form(page, "1")
    page.get_by_test_id("btn-run").click()
    page.wait_for_selector('[data-testid="run-state"][data-state="running"]')
    first = page.evaluate("window.rtm.monitor.runId")
    node(page, "p").click()
    page.wait_for_selector('[data-testid="run-tokens"]:has-text("0 token(s)")')
    console.api("POST", f"/api/runs/{first}/tokens", {"place": "c", "delta": 1, "reason": "e2e"})
    # t fires: p holds the token, and the panel says so (it kept saying 0)
    page.wait_for_selector('[data-testid="run-tokens"]:has-text("1 token(s)")')
    node(page, "c").click()
    page.get_by_test_id("token-dialog").wait_for()
    console.api("POST", f"/api/runs/{first}/stop", {"reason": "end"})
    page.wait_for_selector('[data-testid="run-state"][data-state="stopped"]')
    page.wait_for_selector('[data-testid="token-dialog"]', state="detached")
    run_button = page.get_by_test_id("btn-run")
    assert run_button.is_enabled()  # no Editor first
    run_button.click()
    page.wait_for_function(
        "(id) => window.rtm.monitor.runId && window.rtm.monitor.runId !== id", arg=first
    )
    page.wait_for_selector('[data-testid="run-state"][data-state="running"]')


def test_an_error_toast_expires(page, console):
    page.clock.install()
    net = console.api("POST", "/api/nets", OPERATOR)["id"]
    open_editor(page, console, f"#net={net}")
    page.evaluate("window.rtm.messages.notify('a refused request')")
    page.get_by_test_id("msg-error").wait_for()
    page.clock.fast_forward(25_000)
    page.wait_for_selector('[data-testid="msg-error"]', state="detached")


def test_the_server_health_panel_lists_the_local_processes_live(page, console):
    open_editor(page, console)
    panel = page.get_by_test_id("server-health")
    page.wait_for_selector('[data-testid="server-health"][data-state="open"]')
    # --no-robot: the Puma driver and its task server are skipped, and shown so
    want = {p["name"]: p["state"] for p in console.api("GET", "/api/processes")}
    assert want  # the default local file lists them
    for name, state in want.items():
        row = panel.locator(f'li[data-process="{name}"]')
        assert row.get_attribute("data-state") == state
        assert "0 restart(s)" in row.text_content()
    for s in console.api("GET", "/api/servers"):
        assert (
            panel.locator(f'li[data-server="{s["name"]}"]').get_attribute("data-connected")
            == str(s["connected"]).lower()
        )


def test_stop_ends_the_series_in_the_service(page, console):
    net = console.api("POST", "/api/nets", GRIP)["id"]
    open_editor(page, console, f"#net={net}")
    run_form(page, "4")
    page.get_by_test_id("run-repeat").fill("5")
    page.get_by_test_id("btn-run").click()
    page.wait_for_selector('[data-testid="run-series"][data-state="running"]')
    page.wait_for_selector('[data-testid="run-state"][data-state="running"]')
    page.get_by_test_id("btn-stop").click()
    page.wait_for_selector('[data-testid="run-series"][data-state="stopped"]')
    (series,) = console.api("GET", f"/api/series?net_id={net}")
    assert series["state"] == "stopped" and len(series["run_list"]) < 5
    run = console.api("GET", f"/api/runs/{series['current']}")
    assert run["state"] in ("stopped", "finished")
    assert page.get_by_test_id("btn-run").is_enabled()

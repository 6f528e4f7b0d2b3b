"""The monitor in a real browser against the real service: live token flow,
operator tokens with a reason, step mode, pause/resume/stop, late attach,
and reconnection after the service restarts with no lost or doubled records."""

from __future__ import annotations

import re

import pytest

from tests.e2e.conftest import ARTIFACTS, Service, node, open_editor, run_form

SIM = {"backend": "simulated", "time_scale": 0.0}


def post_net(service, name, places, transitions, arcs, step_place=None):
    doc = {
        "format": "rtm-net",
        "version": 1,
        "name": name,
        "net": {
            "places": [{"id": p, "initial_tokens": m, "role": r} for p, m, r in places],
            "transitions": [{"id": t} for t in transitions],
            "arcs": [{"source": s, "target": t} for s, t in arcs],
        },
        "interpretation": {"step_place": step_place},
        "layout": {
            "nodes": {
                n: {"x": 80 + 120 * i, "y": 160 + 80 * (i % 2)}
                for i, n in enumerate([p for p, _, _ in places] + list(transitions))
            }
        },
    }
    return service.api("POST", "/api/nets", doc)["id"]


def control_net(service, name: str) -> str:
    """c -> t -> p with c a control place: the run waits for an operator token."""
    return post_net(
        service, name, [("c", 0, "control"), ("p", 0, "resource")], ["t"], [("c", "t"), ("t", "p")]
    )


def live_run(service, net: str, start: bool = True) -> dict:
    """A simulated run of ``net`` that stays live at a dead marking; started unless ``start`` False."""
    run = service.api("POST", "/api/runs", {"net_id": net, **SIM, "finish_on_dead": False})
    if start:
        service.api("POST", f"/api/runs/{run['id']}/start")
    return run


def wait_log(page, n):
    """The log panel is refreshed a few times a second: wait until it shows n records."""
    page.wait_for_function(
        f"document.querySelectorAll('[data-testid=record-log] li').length >= {n}"
    )


def log_seqs(page):
    return sorted(
        int(s)
        for s in page.locator('[data-testid="record-log"] li').evaluate_all(
            "(els) => els.map((e) => e.dataset.seq)"
        )
    )


def insert_token(page, place: str, reason: str) -> None:
    """An operator token into ``place`` through its dialog, with ``reason``."""
    node(page, place).click()
    page.get_by_test_id("token-reason").fill(reason)
    page.get_by_test_id("btn-token-insert").click()


def wait_tokens(page, place, n):
    page.wait_for_selector(f'[data-testid="canvas"] [data-id="{place}"][data-tokens="{n}"]')


def open_puma_run_form(page, service, time_scale: str) -> None:
    """The editor on the Puma demo, its run form set to the simulated backend at ``time_scale``."""
    open_editor(page, service, "#net=puma_pick_and_place")
    page.wait_for_selector('[data-testid="canvas"] [data-id="locate"]')
    run_form(page, time_scale)


def test_run_the_puma_net_from_the_editor(page, service):
    open_puma_run_form(page, service, "0.3")
    page.get_by_test_id("btn-run").click()
    page.wait_for_selector('[data-testid="connection-status"][data-state="open"]')
    # A running primitive action is shown with its chosen action, task server and elapsed time.
    running = page.locator('[data-testid="running-actions"] li').first
    running.wait_for()
    assert re.search(r"^\w+: \w+ @ puma \d+\.\d s", running.inner_text()), running.inner_text()
    page.wait_for_selector('[data-testid="record-log"] li[data-type="dispatched"]')
    page.wait_for_selector('[data-testid="run-state"][data-state="finished"]', timeout=60_000)
    run_id = page.evaluate("window.rtm.monitor.runId")
    run = service.api("GET", f"/api/runs/{run_id}")
    # The canvas shows the server's final marking, and the log every record once, in order.
    for p in service.api("GET", "/api/nets/puma_pick_and_place")["document"]["net"]["places"]:
        assert node(page, p["id"]).get_attribute("data-tokens") == str(
            run["marking"].get(p["id"], 0)
        ), p["id"]
    records = service.api("GET", f"/api/runs/{run_id}/records?after=0&limit=10000")
    wait_log(page, len(records))
    assert log_seqs(page) == [r["seq"] for r in records]
    assert page.locator('[data-testid="learned-probabilities"] [data-task="locate"]').count() == 1
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "monitor.png"))


def test_late_attach_and_an_operator_token_into_a_control_place(page, service):
    net = control_net(service, "operator")
    run = live_run(service, net)
    service.api(
        "POST",
        f"/api/runs/{run['id']}/tokens",
        {"place": "c", "delta": 1, "reason": "before attach"},
    )
    # Opening the monitor on a running run shows its current state at once.
    open_editor(page, service, f"#net={net}&run={run['id']}")
    wait_tokens(page, "p", 1)
    page.wait_for_selector('[data-testid="connection-status"][data-state="open"]')
    insert_token(page, "c", "e2e operator")
    wait_tokens(page, "p", 2)
    page.wait_for_selector(
        '[data-testid="record-log"] li[data-type="token_changed"]:has-text("e2e operator")'
    )
    line = page.locator('[data-testid="record-log"] li[data-type="token_changed"]').first
    # text_content: the log's lines are content-visibility: auto, so one
    # scrolled out of view has no rendered text (inner_text is empty)
    assert "e2e operator" in line.text_content()
    assert service.api("GET", f"/api/runs/{run['id']}")["marking"].get("p") == 2
    # Removing from an empty place is refused by the server, and said so.
    page.console_watch.allow("409")
    node(page, "c").click()
    page.get_by_test_id("token-reason").fill("nothing to remove")
    page.get_by_test_id("btn-token-remove").click()
    page.get_by_test_id("msg-error").first.wait_for()


def chain_with_step_place(service):
    return post_net(
        service,
        "stepper",
        [("s", 0, "control"), ("p1", 1, "resource"), ("p2", 0, "resource"), ("p3", 0, "resource")],
        ["t1", "t2"],
        [("s", "t1"), ("s", "t2"), ("p1", "t1"), ("t1", "p2"), ("p2", "t2"), ("t2", "p3")],
        step_place="s",
    )


def run_stepper_from_editor(page, service) -> str:
    """:func:`chain_with_step_place` run from the editor (simulated), followed
    by the monitor once its socket is open; the net's id."""
    net = chain_with_step_place(service)
    open_editor(page, service, f"#net={net}")
    page.wait_for_selector('[data-testid="canvas"] [data-id="p3"]')
    run_form(page)
    page.get_by_test_id("btn-run").click()
    page.wait_for_selector('[data-testid="connection-status"][data-state="open"]')
    return net


def test_step_mode_pause_resume_and_stop(page, service):
    run_stepper_from_editor(page, service)
    page.wait_for_selector('[data-testid="run-state"][data-state="running"]')
    assert node(page, "p1").get_attribute("data-tokens") == "1"
    page.get_by_test_id("btn-step").click()
    wait_tokens(page, "p2", 1)
    assert node(page, "p1").get_attribute("data-tokens") == "0"
    page.get_by_test_id("btn-step").click()
    wait_tokens(page, "p3", 1)
    page.get_by_test_id("btn-pause").click()
    page.wait_for_selector('[data-testid="run-state"][data-state="paused"]')
    page.get_by_test_id("btn-resume").click()
    page.wait_for_selector('[data-testid="run-state"][data-state="running"]')
    page.get_by_test_id("btn-stop").click()
    page.wait_for_selector('[data-testid="run-state"][data-state="stopped"]')
    page.wait_for_selector('[data-testid="record-log"] li[data-type="stopped"]')
    kinds = page.locator('[data-testid="record-log"] li').evaluate_all(
        "(els) => els.map((e) => e.dataset.type)"
    )
    for k in ("token_changed", "fired", "paused", "resumed", "stopped"):
        assert k in kinds, k
    assert kinds.count("fired") == 2


@pytest.fixture
def own_service(tmp_path):
    svc = Service(tmp_path / "data")
    svc.start()
    yield svc
    svc.stop()


@pytest.mark.slow
def test_reconnect_after_the_service_restarts(page, own_service):
    page.console_watch.allow("WebSocket")  # the socket fails while the service is down
    page.console_watch.allow("ERR_CONNECTION_REFUSED")
    service = own_service
    run_stepper_from_editor(page, service)
    page.get_by_test_id("btn-step").click()
    wait_tokens(page, "p2", 1)
    run_id = page.evaluate("window.rtm.monitor.runId")
    service.stop()
    page.wait_for_selector('[data-testid="connection-status"][data-state="connecting"]')
    service.start()
    page.wait_for_selector('[data-testid="connection-status"][data-state="open"]', timeout=30_000)
    # The run goes on after the restart (resume restarts an interrupted run) and steps again.
    service.api("POST", f"/api/runs/{run_id}/resume")
    page.wait_for_selector('[data-testid="run-state"][data-state="running"]')
    page.get_by_test_id("btn-step").click()
    wait_tokens(page, "p3", 1)
    records = service.api("GET", f"/api/runs/{run_id}/records?after=0&limit=10000")
    page.wait_for_function(f"window.rtm.monitor.state.lastSeq >= {records[-1]['seq']}")
    wait_log(page, len(records))
    assert log_seqs(page) == [r["seq"] for r in records]  # none lost, none doubled
    assert page.evaluate("window.rtm.monitor.socket.reconnects") >= 1


def test_breakpoint_on_a_transition_pauses_the_run(page, service):
    net = control_net(service, "breakpoint")
    run = live_run(service, net)
    open_editor(page, service, f"#net={net}&run={run['id']}")
    page.wait_for_selector('[data-testid="connection-status"][data-state="open"]')
    node(page, "t").click()
    page.get_by_test_id("prop-breakpoint").check()
    page.wait_for_function("window.rtm.monitor.state.breakpoints.includes('t')")
    # the renderer marks the node on its next frame: wait for it, do not race it
    page.wait_for_function(
        """() => document.querySelector('[data-testid="canvas"] [data-id="t"]')
                 .classList.contains('breakpoint')"""
    )
    stored = service.api("GET", f"/api/runs/{run['id']}")["breakpoints"]
    assert "t" in stored["transitions"]
    insert_token(page, "c", "go")
    page.wait_for_selector('[data-testid="run-state"][data-state="paused"]')
    page.wait_for_selector('[data-testid="record-log"] li[data-type="breakpoint_hit"]')
    assert node(page, "p").get_attribute("data-tokens") == "0"
    node(page, "t").click()
    page.get_by_test_id("prop-breakpoint").uncheck()
    page.get_by_test_id("btn-resume").click()
    wait_tokens(page, "p", 1)


def test_step_mode_without_a_step_place(page, service):
    """Step on a net that declares no step place: the run holds (paused,
    stepping), each grant lets one transition fire, Resume frees it."""
    net = post_net(
        service,
        "no step place",
        [("c", 0, "control"), ("p", 1, "resource"), ("q", 0, "resource")],
        ["t", "u"],
        [("c", "t"), ("t", "q"), ("p", "u"), ("u", "q")],
    )
    run_id = live_run(service, net)["id"]
    # u fires freely at once; then the run waits on the control place c.
    open_editor(page, service, f"#net={net}&run={run_id}")
    page.wait_for_selector('[data-testid="connection-status"][data-state="open"]')
    wait_tokens(page, "q", 1)
    page.get_by_test_id("btn-step").click()
    page.wait_for_selector('[data-testid="run-state"][data-state="paused"][data-stepping="1"]')
    view = service.api("GET", f"/api/runs/{run_id}")
    assert view["stepping"] is True and view["step_pending"] == 1
    # The operator's token enables t; the pending grant is spent on it.
    insert_token(page, "c", "let t go")
    wait_tokens(page, "q", 2)
    page.wait_for_selector('[data-testid="run-state"][data-state="paused"][data-stepping="0"]')
    # A second token: held (no grant left), until Resume.
    insert_token(page, "c", "held")
    wait_tokens(page, "c", 1)
    assert node(page, "q").get_attribute("data-tokens") == "2"
    page.get_by_test_id("btn-resume").click()
    page.wait_for_selector('[data-testid="run-state"][data-state="running"]:not([data-stepping])')
    wait_tokens(page, "q", 3)
    records = service.api("GET", f"/api/runs/{run_id}/records?after=0&limit=10000")
    wait_log(page, len(records))
    assert log_seqs(page) == [r["seq"] for r in records]  # the history before the attach too
    kinds = page.locator('[data-testid="record-log"] li').evaluate_all(
        "(els) => els.map((e) => e.dataset.type)"
    )
    assert kinds.count("step_granted") == 1 and kinds.count("fired") == 3
    assert sorted(kinds) == sorted(r["type"] for r in records)


def test_a_series_of_runs_trains_the_learning_scheme(page, service):
    """Runs x N: each run starts when the previous one finished, and the
    learned probabilities shown are the service's after the last one."""
    net = "puma_pick_and_place"
    before = service.api("GET", f"/api/nets/{net}/learning")["tasks"]["locate"]["steps"]
    runs_before = {r["id"] for r in service.api("GET", f"/api/runs?net_id={net}")}
    open_editor(page, service, f"#net={net}")
    page.wait_for_selector('[data-testid="canvas"] [data-id="locate"]')
    run_form(page, "0")
    page.get_by_test_id("run-repeat").fill("4")
    page.get_by_test_id("btn-run").click()
    page.wait_for_selector('[data-testid="run-series"][data-state="done"]', timeout=120_000)
    assert page.get_by_test_id("run-series").inner_text() == "series of 4 runs done"
    runs = [r for r in service.api("GET", f"/api/runs?net_id={net}") if r["id"] not in runs_before]
    assert len(runs) == 4 and all(r["state"] == "finished" for r in runs), runs
    after = service.api("GET", f"/api/nets/{net}/learning")
    locate_runs = sum(
        sum(
            1
            for rec in service.api("GET", f"/api/runs/{r['id']}/records?after=0&limit=10000")
            if rec["type"] == "action_finished"
            and rec["place"] == "locate"
            and not rec.get("ignored")
        )
        for r in runs
    )
    assert after["tasks"]["locate"]["steps"] == before + locate_runs >= before + 4
    # The panel shows the service's learned state after the last run: per
    # action the trials equal the locate records of every run of the net.
    page.wait_for_selector(
        f'[data-testid="learned-probabilities"] [data-task="locate"]'
        f'[data-steps="{after["tasks"]["locate"]["steps"]}"]'
    )
    finished: dict[str, int] = {}
    errors: dict[str, int] = {}
    last_dispatch = None
    for r in sorted(service.api("GET", f"/api/runs?net_id={net}"), key=lambda r: r["created_at"]):
        for rec in service.api("GET", f"/api/runs/{r['id']}/records?after=0&limit=10000"):
            if rec.get("place") != "locate":
                continue
            if rec["type"] == "action_finished" and not rec.get("ignored"):
                finished[rec["action"]] = finished.get(rec["action"], 0) + 1
                errors[rec["action"]] += rec["status"] == "error"
            elif rec["type"] == "dispatched":
                errors.setdefault(rec["action"], 0)
                last_dispatch = rec
    for a in after["tasks"]["locate"]["actions"]:
        row = page.locator(
            f'[data-testid="learned-probabilities"] [data-task="locate"] tr[data-action="{a["name"]}"]'
        )
        assert int(row.get_attribute("data-trials")) == finished.get(a["name"], 0) == a["trials"]
        assert int(row.get_attribute("data-errors")) == errors.get(a["name"], 0) == a["errors"]
        assert float(row.get_attribute("data-p")) == a["probability"]
    # the last selection is marked, with why; every dispatch of the run shown says why
    newest = max(runs, key=lambda r: r["created_at"])["id"]
    page.wait_for_function("(id) => window.rtm.monitor.runId === id", arg=newest)
    page.wait_for_function(
        "(r) => document.querySelector('[data-testid=learned-probabilities] [data-task=locate]"
        " [data-testid=learned-why]')?.textContent.includes(r)",
        arg=last_dispatch["selection"]["reason"],
    )
    why = page.locator(
        '[data-testid="learned-probabilities"] [data-task="locate"] [data-testid="learned-why"]'
    )
    assert why.get_attribute("data-action") == last_dispatch["action"]
    assert last_dispatch["selection"]["reason"] in why.text_content()
    shown_run = page.evaluate("window.rtm.monitor.runId")
    for rec in service.api("GET", f"/api/runs/{shown_run}/records?after=0&limit=10000"):
        if rec["type"] == "dispatched":
            line = page.locator(f'[data-testid="record-log"] li[data-seq="{rec["seq"]}"]')
            assert rec["selection"]["reason"] in line.text_content()
    assert "eq. (9)" in page.get_by_test_id("learned-note").text_content()
    curve = page.locator('[data-testid="learning-curve"][data-task="locate"]')
    assert int(curve.get_attribute("data-points")) == sum(finished.values())
    assert int(curve.get_attribute("data-runs")) >= 4


def test_the_run_list_leads_back_to_a_run_left(page, service):
    """Leaving the monitor (Editor) mid-run and coming back through the list
    of the net's runs: the run is followed again, at its current state."""
    net = control_net(service, "run list")
    first = service.api("POST", "/api/runs", {"net_id": net, **SIM, "finish_on_dead": False})
    second = service.api("POST", "/api/runs", {"net_id": net, **SIM, "finish_on_dead": False})
    for r in (first, second):
        service.api("POST", f"/api/runs/{r['id']}/start")
    open_editor(page, service, f"#net={net}&run={first['id']}")
    page.wait_for_selector('[data-testid="connection-status"][data-state="open"]')
    page.get_by_test_id("btn-edit").click()
    page.wait_for_selector('[data-testid="connection-status"][data-state="idle"]')
    # Meanwhile someone puts a token into the second run.
    service.api(
        "POST", f"/api/runs/{second['id']}/tokens", {"place": "c", "delta": 1, "reason": "other"}
    )
    runs = page.get_by_test_id("run-list")
    runs.focus()
    page.wait_for_function(
        "(id) => [...document.querySelectorAll('[data-testid=run-list] option')]"
        ".some((o) => o.value === id)",
        arg=second["id"],
    )
    values = runs.locator("option").evaluate_all("(os) => os.map((o) => o.value)")
    assert values == ["", second["id"], first["id"]]  # newest first
    runs.select_option(second["id"])
    page.wait_for_selector('[data-testid="connection-status"][data-state="open"]')
    assert page.evaluate("window.rtm.monitor.runId") == second["id"]
    wait_tokens(page, "p", 1)
    records = service.api("GET", f"/api/runs/{second['id']}/records?after=0&limit=10000")
    wait_log(page, len(records))
    assert log_seqs(page) == [r["seq"] for r in records]


def test_an_attach_overtaken_by_another_keeps_out_of_the_run_shown(page, service):
    """The next run of a series (or a pick in the run list) is attached while
    the previous attach still waits for its run's records: when they come,
    they belong to a run no longer shown and must neither enter its log nor
    take its socket. The older run's records answer late on purpose."""
    net = control_net(service, "overtaken attach")
    older, newer = (live_run(service, net) for _ in range(2))
    for run, n in ((older, 3), (newer, 1)):
        for _ in range(n):
            service.api(
                "POST",
                f"/api/runs/{run['id']}/tokens",
                {"place": "c", "delta": 1, "reason": f"for {run['id']}"},
            )
    held = []
    page.route(f"**/api/runs/{older['id']}/records*", lambda route: held.append(route))
    open_editor(page, service, f"#net={net}&run={older['id']}")
    for _ in range(200):  # the older attach is now waiting for its records
        if held:
            break
        page.wait_for_timeout(25)
    assert held, "the older run's records were never asked for"
    page.evaluate("(id) => window.rtm.monitor.attach(id)", newer["id"])
    page.wait_for_selector('[data-testid="connection-status"][data-state="open"]')
    records = service.api("GET", f"/api/runs/{newer['id']}/records?after=0&limit=10000")
    wait_log(page, len(records))
    with page.expect_request_finished(lambda r: f"/api/runs/{older['id']}/records" in r.url):
        for route in held:
            route.continue_()
    page.evaluate("() => new Promise((done) => setTimeout(done, 300))")  # its continuation ran
    assert page.evaluate("window.rtm.monitor.runId") == newer["id"]
    assert page.evaluate("new URLSearchParams(location.hash.slice(1)).get('run')") == newer["id"]
    assert log_seqs(page) == [r["seq"] for r in records]
    log = page.get_by_test_id("record-log").text_content() or ""
    assert f"for {newer['id']}" in log and f"for {older['id']}" not in log
    wait_tokens(page, "p", 1)  # the newer run's marking, from its own socket


def test_start_in_step_mode_holds_the_first_firing(page, service):
    open_puma_run_form(page, service, "0")
    page.get_by_test_id("run-step-mode").check()
    page.get_by_test_id("btn-run").click()
    page.wait_for_selector('[data-testid="run-state"][data-state="paused"][data-stepping="0"]')
    # t_start is enabled at m0, yet held: the start token stays.
    assert node(page, "start").get_attribute("data-tokens") == "1"
    run_id = page.evaluate("window.rtm.monitor.runId")
    assert service.api("GET", f"/api/runs/{run_id}")["options"]["step_mode"] is True
    page.get_by_test_id("btn-step").click()
    wait_tokens(page, "start", 0)
    records = service.api("GET", f"/api/runs/{run_id}/records?after=0&limit=10000")
    assert [r["transition"] for r in records if r["type"] == "fired"] == ["t_start"]
    page.get_by_test_id("btn-resume").click()
    page.wait_for_selector('[data-testid="run-state"][data-state="finished"]', timeout=60_000)

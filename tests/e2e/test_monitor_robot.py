"""The monitor beside the live robot, end to end in a real browser.

``rtm serve`` starts WITH its default local processes (nets/examples/local.toml:
the simulated Puma driver with its viser scene and the Puma task server),
and Debian's chromium (software WebGL) opens the editor on the demo net:

- the viser scene of the robot is embedded beside the net, at the address
  /api/health gives, and its client draws the Puma (robot-coloured pixels in
  the frame's region of the page screenshot; artifacts/monitor_with_robot.png);
- a run started from the editor on the real task server shows its primitive
  actions on server "puma", moves the tokens, ends, and leaves the canvas on
  the server's marking with every record once in the log, while the arm
  really moves (its joint angles read through the RSI during the run);
- an operator token into the control place ``start`` is logged with its
  reason and makes the robot perform a second pick-and-place cycle.

The page fixture fails a test on any console error of the page or of the
viser frame (viser only logs and warns there: nothing is allowed).
"""

from __future__ import annotations

import copy
import json
import re
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from robot_sim.rsi import Rsi
from robot_sim.viewer.scene import LINK_RGB
from tests.e2e.conftest import (
    ARTIFACTS,
    ROOT,
    WEBGL_ARGS,
    Service,
    free_port,
    launch_chromium,
    node,
    open_editor,
)

pytestmark = pytest.mark.slow

DEMO = "puma_pick_and_place"
# The simulated Puma paced at 4x the clock: a pick and place takes seconds,
# and its motions still last long enough to be seen (and sampled) moving.
REALTIME_FACTOR = "4"


@pytest.fixture(scope="module")
def robot_service(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Service]:
    data = tmp_path_factory.mktemp("rtm-e2e-robot") / "data"
    svc = Service(
        data,
        robot=True,
        args=("--viser-port", str(free_port()), "--robot-realtime-factor", REALTIME_FACTOR),
        timeout=180,
    )
    svc.start()
    yield svc
    svc.stop()


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    """This module's chromium renders WebGL in software (the viser scene)."""
    yield from launch_chromium(WEBGL_ARGS)


# ---------------------------------------------------------------- helpers


def link_mask(png: bytes) -> np.ndarray:
    """Pixels of the Puma's link colour under any shading (orange hue, not
    grey, not yellow): the criterion of tests/e2e/test_viser_screenshot.py."""
    import imageio.v3 as iio

    img = iio.imread(png, extension=".png")[..., :3].astype(float)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    ratio_g = LINK_RGB[1] / LINK_RGB[0]
    return (r > 80) & (g > (ratio_g - 0.22) * r) & (g < (ratio_g + 0.25) * r) & (b < 0.35 * g + 6)


def viser_frame(page, url: str):
    """The viser client's frame inside the editor page."""
    frame = page.get_by_test_id("viser-frame")
    frame.scroll_into_view_if_needed()
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        for f in page.frames:
            if f.url.startswith(url):
                return f
        page.wait_for_timeout(200)
    pytest.fail(f"no frame loaded {url}: {[f.url for f in page.frames]}")


def prepare_scene(page, url: str) -> object:
    """Wait until the viser client in the frame is connected and hide its
    software-WebGL toast (headless only; its accent bar is orange too)."""
    f = viser_frame(page, url)
    f.wait_for_selector("canvas", timeout=60_000)
    f.add_style_tag(content=".mantine-Notifications-root{display:none !important}")
    f.get_by_text("Connected", exact=True).first.wait_for(timeout=60_000)
    return f


def panel_folded(f) -> bool:
    """viser's control panel is folded away (the driver minimises it, and the
    monitor lays the frame out at desktop width, so no bottom sheet covers the
    scene): its expanded panel would show the server address field."""
    return (
        f.locator('input[value^="ws://"]').count() == 0
        or not f.locator('input[value^="ws://"]').first.is_visible()
    )


def robot_pixels(page, min_pixels: int) -> tuple[np.ndarray, bytes]:
    """The robot-coloured pixels of the viser frame's region of the page
    screenshot, waiting (up to 90 s) for the first frames to be drawn."""
    box = page.get_by_test_id("viser-frame").bounding_box()
    clip = {k: box[k] for k in ("x", "y", "width", "height")}
    deadline = time.monotonic() + 90
    while True:
        shot = page.screenshot(clip=clip)
        mask = link_mask(shot)
        mask[-70:, :70] = False  # viser's axes gizmo
        if mask.sum() >= min_pixels or time.monotonic() > deadline:
            return mask, shot
        page.wait_for_timeout(500)


def watch_tokens(page) -> None:
    """Record every data-tokens change of the canvas nodes in window.__tokenTrail."""
    page.evaluate(
        """() => {
        window.__tokenTrail = [];
        const canvas = document.querySelector('[data-testid=canvas]');
        new MutationObserver((ms) => {
          for (const m of ms) window.__tokenTrail.push([m.target.dataset.id, m.target.dataset.tokens]);
        }).observe(canvas, { subtree: true, attributes: true, attributeFilter: ['data-tokens'] });
      }"""
    )


class ArmWatch:
    """Samples the driver's joint angles through the RSI while a run goes on."""

    def __init__(self, socket_path: Path) -> None:
        self.rsi = Rsi(str(socket_path), timeout_s=5)
        self.home = np.array(self.rsi.state()["home_q_rad"])
        self.samples: list[np.ndarray] = []
        self.errors: list[str] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self.samples.append(np.array(self.rsi.state()["q_rad"]))
            except Exception as err:  # reported by the test, never swallowed
                self.errors.append(repr(err))
            self._stop.wait(0.05)

    def __enter__(self) -> ArmWatch:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(10)

    def largest_excursion(self) -> float:
        """Largest joint distance from home (rad) seen."""
        return max((float(np.abs(q - self.home).max()) for q in self.samples), default=0.0)


def records_of(service: Service, run_id: str) -> list[dict]:
    return service.api("GET", f"/api/runs/{run_id}/records?after=0&limit=10000")


def log_seqs(page) -> list[int]:
    return sorted(
        int(s)
        for s in page.locator('[data-testid="record-log"] li').evaluate_all(
            "(els) => els.map((e) => e.dataset.seq)"
        )
    )


def assert_canvas_and_log_match(page, service: Service, run_id: str, net_id: str) -> dict:
    """The canvas shows the server's marking, the log every record once."""
    run = service.api("GET", f"/api/runs/{run_id}")
    for p in service.api("GET", f"/api/nets/{net_id}")["document"]["net"]["places"]:
        got = node(page, p["id"]).get_attribute("data-tokens")
        assert got == str(run["marking"].get(p["id"], 0)), (p["id"], got, run["marking"])
    records = records_of(service, run_id)
    page.wait_for_function(
        f"document.querySelectorAll('[data-testid=record-log] li').length >= {len(records)}"
    )
    assert log_seqs(page) == [r["seq"] for r in records]
    return run


def start_from_editor_on_task_servers(page) -> str:
    """Run from the editor with the actions on the real task servers."""
    backend = page.get_by_test_id("run-backend")
    backend.select_option("servers")
    assert backend.input_value() == "servers"
    page.get_by_test_id("btn-run").click()
    page.wait_for_selector('[data-testid="connection-status"][data-state="open"]')
    return page.evaluate("window.rtm.monitor.runId")


# ------------------------------------------------------------------ tests


def test_the_robot_scene_is_shown_beside_the_net(page, robot_service):
    health = robot_service.api("GET", "/api/health")
    url = health["viser_url"]
    assert url and re.fullmatch(r"http://127\.0\.0\.1:\d+/", url), health
    open_editor(page, robot_service, f"#net={DEMO}")
    page.wait_for_selector('[data-testid="canvas"] [data-id="locate"]')
    # No run yet: the scene is there from opening the editor, at the service's address.
    assert page.evaluate("window.rtm.monitor.runId") is None
    frame = page.get_by_test_id("viser-frame")
    frame.wait_for()
    assert frame.get_attribute("src") == url
    assert page.get_by_test_id("viser-link").get_attribute("href") == url
    assert page.get_by_test_id("viser-link").get_attribute("target") == "_blank"
    # Nothing to fold by hand: the robot is in view as the page opens.
    assert panel_folded(prepare_scene(page, url))
    assert float(frame.get_attribute("data-scale")) < 1  # laid out wide, scaled to fit
    canvas = page.get_by_test_id("canvas").bounding_box()
    box = frame.bounding_box()
    assert box["x"] >= canvas["x"] + canvas["width"] - 1, (box, canvas)  # beside the net
    assert box["width"] >= 300 and box["height"] >= 250, box
    mask, shot = robot_pixels(page, 400)
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "monitor_with_robot.png"))
    (ARTIFACTS / "monitor_with_robot_scene.png").write_bytes(shot)
    assert mask.sum() >= 400, "no robot-coloured region in artifacts/monitor_with_robot_scene.png"
    ys, xs = np.nonzero(mask)
    assert ys.max() - ys.min() > 40 and xs.max() - xs.min() > 25  # an arm, not a speck

    # Enlarged, the scene stays beside the net, bigger, in view, and still drawn.
    page.get_by_test_id("viser-enlarge").click()
    page.wait_for_function(
        f"document.querySelector('[data-testid=viser-frame]').getBoundingClientRect().width"
        f" > {1.5 * box['width']}"
    )
    assert page.get_by_test_id("viser-enlarge").get_attribute("aria-pressed") == "true"
    big = frame.bounding_box()
    canvas = page.get_by_test_id("canvas").bounding_box()
    assert big["x"] >= canvas["x"] + canvas["width"] - 1, (big, canvas)
    assert big["height"] > 1.5 * box["height"], (big, box)
    assert big["y"] >= 0 and big["y"] + big["height"] <= page.viewport_size["height"], big
    assert frame.get_attribute("src") == url  # the same client: not reloaded
    assert panel_folded(prepare_scene(page, url))
    mask_big, _ = robot_pixels(page, 2 * int(mask.sum()))
    page.screenshot(path=str(ARTIFACTS / "monitor_with_robot_large.png"))
    assert mask_big.sum() >= 2 * mask.sum(), (int(mask_big.sum()), int(mask.sum()))
    page.get_by_test_id("viser-enlarge").click()
    assert page.get_by_test_id("viser-enlarge").get_attribute("aria-pressed") == "false"


def test_a_run_on_the_real_robot_from_the_editor(page, robot_service):
    open_editor(page, robot_service, f"#net={DEMO}")
    page.wait_for_selector('[data-testid="canvas"] [data-id="locate"]')
    watch_tokens(page)
    with ArmWatch(robot_service.data / "puma.sock") as arm:
        run_id = start_from_editor_on_task_servers(page)
        # A running primitive action is shown on its task server, "puma".
        running = page.locator('[data-testid="running-actions"] li').first
        running.wait_for(timeout=30_000)
        assert re.search(r"^\w+: \w+ @ puma \d+\.\d s", running.inner_text()), running.inner_text()
        page.wait_for_selector('[data-testid="run-state"][data-state="finished"]', timeout=180_000)
    assert arm.errors == []
    # The health panel shows the Puma task server connected, speaking protocol 1.
    page.wait_for_selector(
        '[data-testid="server-health"] li[data-server="puma"][data-connected="true"]'
    )
    health = page.locator('[data-testid="server-health"] li[data-server="puma"]').text_content()
    assert "protocol 1" in health, health
    run = assert_canvas_and_log_match(page, robot_service, run_id, DEMO)
    records = records_of(robot_service, run_id)
    assert {r["server"] for r in records if r["type"] == "dispatched"} == {"puma"}
    # The caption under the scene follows the record that moved the robot last.
    moved_last = [
        r
        for r in records
        if r["type"] in ("action_started", "action_finished") and not r.get("ignored")
    ][-1]
    caption = page.get_by_test_id("viser-caption")
    assert caption.get_attribute("data-seq") == str(moved_last["seq"])
    assert caption.get_attribute("data-request") == moved_last["request_id"]
    end = records[-1]
    assert end["type"] == "run_finished"
    if end["reason"] == "goal":
        assert run["marking"].get("done") == 1
    else:  # the simulated robot may fail an action; the net then recovers or ends dead
        assert end["reason"] == "dead", end
    # The tokens moved on the canvas: the start token left, a primitive task held one.
    trail = page.evaluate("window.__tokenTrail")
    assert ["start", "0"] in trail, trail
    tasks = {"locate", "approach", "grasp", "transport", "release", "home", "recover"}
    assert any(p in tasks and n == "1" for p, n in trail), trail
    # The arm really moved while the run went on, away from home and back.
    moved = [r for r in records if r["type"] == "action_finished" and r["status"] == "success"]
    if any(r["place"] == "approach" for r in moved):
        assert arm.largest_excursion() > 0.2, arm.largest_excursion()
    homes = [r for r in records if r["type"] == "action_finished" and r["place"] == "home"]
    if end["reason"] == "goal" and homes[-1]["status"] == "success":
        # back home at the end (the home action's tolerance is 0.02 rad)
        q_end = np.array(arm.rsi.state()["q_rad"])
        assert np.abs(q_end - arm.home).max() < 0.05, q_end - arm.home


def two_cycle_demo(service: Service) -> str:
    """The demo net with goal "done: 2": one run does two pick-and-place
    cycles, the second one started by the operator's token in ``start``."""
    doc = json.loads((ROOT / "nets" / "examples" / f"{DEMO}.json").read_text())
    doc = copy.deepcopy(doc)
    doc["name"] = "Puma pick and place, two cycles"
    doc["interpretation"]["goal_marking"] = {"done": 2}
    return service.api("POST", "/api/nets", doc)["id"]


def test_an_operator_token_starts_a_second_cycle_of_the_robot(page, robot_service):
    net = two_cycle_demo(robot_service)
    # finish_on_dead false: after the first cycle the run waits for the operator.
    run = robot_service.api(
        "POST", "/api/runs", {"net_id": net, "backend": "servers", "finish_on_dead": False}
    )
    run_id = run["id"]
    # Attached before it starts, the monitor receives every record of the run.
    open_editor(page, robot_service, f"#net={net}&run={run_id}")
    page.wait_for_selector('[data-testid="connection-status"][data-state="open"]')
    robot_service.api("POST", f"/api/runs/{run_id}/start")
    # Tokens are conserved along start -> tasks -> done (t_recovered gives start
    # its token back): done = 1 means the first cycle is over and nothing is left to fire.
    page.wait_for_selector(
        '[data-testid="canvas"] [data-id="done"][data-tokens="1"]', timeout=180_000
    )
    assert page.get_by_test_id("run-state").get_attribute("data-state") == "running"
    before = records_of(robot_service, run_id)
    node(page, "start").click()
    page.get_by_test_id("token-reason").fill("e2e: one more object")
    page.get_by_test_id("btn-token-insert").click()
    page.wait_for_selector(
        '[data-testid="record-log"] li[data-type="token_changed"]:has-text("e2e: one more object")'
    )
    page.wait_for_selector('[data-testid="run-state"][data-state="finished"]', timeout=180_000)
    run = assert_canvas_and_log_match(page, robot_service, run_id, net)
    records = records_of(robot_service, run_id)
    changed = [r for r in records if r["type"] == "token_changed"]
    assert [(r["place"], r["delta"], r["why"]) for r in changed] == [
        ("start", 1, "e2e: one more object")
    ]
    assert records[-1]["type"] == "run_finished" and records[-1]["reason"] == "goal"
    assert run["marking"].get("done") == 2
    # The second cycle ran on the robot: dispatched after the operator's token.
    later = [r for r in records if r["type"] == "dispatched" and r["seq"] > changed[0]["seq"]]
    assert {r["place"] for r in later} >= {"locate", "approach", "grasp", "home"}, later
    assert {r["server"] for r in later} == {"puma"}
    assert len(records) > len(before)


STEPS = 3
# The page's own view of the run (window.rtm.monitor.state, fed by the
# websocket): held in step mode with nothing pending, at least k + 1 stepped
# firings, and the primitive actions the (k+1)-th started finished on the robot.
SPENT = """(k) => {
  const s = window.rtm.monitor.state;
  if (s.runState === 'finished') return true;
  const stepped = s.log.filter((r) => r.type === 'fired' && 'step_pending' in r);
  if (s.runState !== 'paused' || !s.stepping || s.stepPending !== 0 || stepped.length <= k) return false;
  const after = s.log.filter((r) => r.seq > stepped[k].seq);
  const done = new Set(after.filter((r) => r.type === 'action_finished').map((r) => r.request_id));
  return after.filter((r) => r.type === 'dispatched').every((r) => done.has(r.request_id));
}"""


def test_step_the_puma_demo_from_the_editor(page, robot_service):
    """Step mode without a step place (paper IV): the first click on Step
    holds the run, each click lets exactly one transition fire, whose
    primitive actions run on the robot; Resume runs the net to its end."""
    net = json.loads((ROOT / "nets" / "examples" / f"{DEMO}.json").read_text())
    tasks = {t["place"] for t in net["interpretation"]["primitive_tasks"]}
    starts = {
        t["id"]: sorted(
            a["target"]
            for a in net["net"]["arcs"]
            if a["source"] == t["id"] and a["target"] in tasks
        )
        for t in net["net"]["transitions"]
    }
    open_editor(page, robot_service, f"#net={DEMO}")
    page.wait_for_selector('[data-testid="canvas"] [data-id="locate"]')
    run_id = start_from_editor_on_task_servers(page)
    state = page.get_by_test_id("run-state")
    for k in range(STEPS):
        page.get_by_test_id("btn-step").click()
        page.wait_for_function(SPENT, arg=k, timeout=120_000)
        if state.get_attribute("data-state") == "finished":  # the end came within the steps
            break
        # Shown held in step mode, nothing pending; the log has the firing.
        assert state.get_attribute("data-state") == "paused"
        assert state.get_attribute("data-stepping") == "0"
        assert "(stepping, 0 pending)" in state.inner_text()
        records = records_of(robot_service, run_id)
        (paused,) = [r for r in records if r["type"] == "paused"]
        fired = [r for r in records if r["type"] == "fired"]
        stepped = [r for r in fired if r["seq"] > paused["seq"]]
        # exactly one firing per click, none while held
        assert len(stepped) == k + 1, stepped
        assert [r.get("step_pending") for r in stepped] == [0] * (k + 1)
        page.wait_for_function(
            "(n) => document.querySelectorAll("
            "'[data-testid=record-log] li[data-type=fired]').length === n",
            arg=len(fired),
        )
        # its primitive actions went to the Puma task server and finished there
        mine = [r for r in records if r["seq"] > stepped[k]["seq"]]
        sent = [r for r in mine if r["type"] == "dispatched"]
        assert sorted(r["place"] for r in sent) == starts[stepped[k]["transition"]]
        assert {r["server"] for r in sent} <= {"puma"}
        ended = {r["request_id"] for r in mine if r["type"] == "action_finished"}
        assert {r["request_id"] for r in sent} <= ended
    grants = [r for r in records_of(robot_service, run_id) if r["type"] == "step_granted"]
    assert [g["pending"] for g in grants] == [1] * len(grants)  # each click spent before the next
    held = state.get_attribute("data-state") != "finished"
    if held:
        page.get_by_test_id("btn-resume").click()
        page.wait_for_selector('[data-testid="run-state"][data-state="finished"]', timeout=180_000)
    assert state.get_attribute("data-stepping") is None
    run = assert_canvas_and_log_match(page, robot_service, run_id, DEMO)
    records = records_of(robot_service, run_id)
    assert records[-1]["type"] == "run_finished"
    if records[-1]["reason"] == "goal":
        assert run["marking"].get("done") == 1
    else:  # the simulated robot may fail an action; the net then recovers or ends dead
        assert records[-1]["reason"] == "dead", records[-1]
    assert {r["server"] for r in records if r["type"] == "dispatched"} == {"puma"}
    # Resume left step mode with no grant unspent.
    resumed = [r["cleared_steps"] for r in records if r["type"] == "resumed"]
    assert resumed == ([0] if held else [])

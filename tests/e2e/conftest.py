"""Real-browser end-to-end fixtures: the rtm service (``rtm serve``) on a free
port with a fresh data directory, Debian's chromium driven by playwright,
a page that fails its test on any console error, and screenshots in
artifacts/ (gitignored)."""

from __future__ import annotations

import json
import os
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest

from backend import launch
from tests.conftest import REFERENCE, ROOT, free_port, reference  # noqa: F401 (for the e2e tests)

ARTIFACTS = ROOT / "artifacts"
CHROMIUM = os.environ.get("RTM_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
WEBGL_ARGS = ["--use-gl=swiftshader", "--enable-unsafe-swiftshader"]
"""Software WebGL for pages that draw a 3D scene (viser) under --disable-gpu."""


class Service:
    """``rtm serve`` (via :func:`backend.launch.serve`) on a free port; can be
    restarted on the same port and data.

    By default without the robot (``--no-robot``); ``robot=True`` starts the
    default local processes (the simulated Puma driver with its viser scene
    and the Puma task server) and ``args`` are further ``rtm serve`` options
    (e.g. ``--viser-port``, ``--robot-realtime-factor``)."""

    def __init__(
        self,
        data: Path,
        port: int | None = None,
        *,
        robot: bool = False,
        args: tuple[str, ...] | list[str] = (),
        timeout: float = 60.0,
    ) -> None:
        self.data = data
        self.port = port or free_port()
        self.robot = robot
        self.args = list(args)
        self.timeout = timeout
        self.proc: launch.Service | None = None
        self.log = data.parent / f"serve-{self.port}.log"

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self) -> None:
        self.data.mkdir(parents=True, exist_ok=True)
        args = [*([] if self.robot else ["--no-robot"]), *self.args]
        self.proc = launch.serve(
            self.data, port=self.port, args=args, log=self.log, timeout_s=self.timeout
        )

    def stop(self) -> None:
        if self.proc is not None:
            self.proc.stop(timeout_s=15)
            self.proc = None

    def api(self, method: str, path: str, body: object | None = None) -> object:
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(f"{self.url}{path}", data=data, method=method)
        if data is not None:
            req.add_header("Content-Type", "application/json")
        with urllib.request.urlopen(req, timeout=30) as r:
            text = r.read()
        return json.loads(text) if text else None


@pytest.fixture(scope="session")
def service(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Service]:
    svc = Service(tmp_path_factory.mktemp("rtm-e2e") / "data")
    svc.start()
    yield svc
    svc.stop()


def launch_chromium(extra_args: tuple[str, ...] | list[str] = ()) -> Iterator[object]:
    """Debian's chromium under playwright (a generator: the body of a browser fixture)."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.fail("playwright is not installed: pip install playwright==1.66.0 (the test extra)")
    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} not found: apt-get install -y chromium")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=[*CHROMIUM_ARGS, *extra_args])
        yield b
        b.close()


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    """One chromium per test module. Playwright's sync API keeps an asyncio
    loop running in the main thread while it lives, so a session-wide browser
    would break every later test that calls asyncio.run()."""
    yield from launch_chromium()


class ConsoleWatch:
    def __init__(self) -> None:
        self.errors: list[str] = []
        self.allowed: list[str] = []

    def allow(self, fragment: str) -> None:
        """A console error this test provokes on purpose (e.g. the server going away)."""
        self.allowed.append(fragment)

    def unexpected(self) -> list[str]:
        return [e for e in self.errors if not any(a in e for a in self.allowed)]


@pytest.fixture
def page(browser, request) -> Iterator[object]:
    ctx = browser.new_context(viewport={"width": 1400, "height": 900}, accept_downloads=True)
    pg = ctx.new_page()
    pg.set_default_timeout(15_000)
    watch = ConsoleWatch()
    pg.on(
        "console",
        lambda m: watch.errors.append(f"console.{m.type}: {m.text}") if m.type == "error" else None,
    )
    pg.on("pageerror", lambda e: watch.errors.append(f"pageerror: {e}"))
    pg.console_watch = watch
    yield pg
    ARTIFACTS.mkdir(exist_ok=True)
    try:
        pg.screenshot(path=str(ARTIFACTS / f"{request.node.name}.png"))
    finally:
        ctx.close()
    assert watch.unexpected() == [], "console errors in the page"


def open_editor(page, service: Service, hash_: str = "") -> None:
    page.goto(f"{service.url}/{hash_}")
    page.wait_for_selector('[data-testid="server-status"][data-state="online"]')


def run_form(page, time_scale: str | None = None, *, backend: str = "simulated") -> None:
    """The editor's run form: the backend and (if given) the time scale."""
    page.get_by_test_id("run-backend").select_option(backend)
    if time_scale is not None:
        page.get_by_test_id("run-time-scale").fill(time_scale)


def analyze(page, kind: str, params: str = "") -> None:
    """One analysis from the editor's panel (``kind``, JSON ``params``), awaited until done."""
    page.get_by_test_id("analysis-kind").select_option(kind)
    page.get_by_test_id("analysis-params").fill(params)
    page.get_by_test_id("btn-analyze").click()
    page.wait_for_selector(
        f'[data-testid="analysis-progress"]:has-text("{kind}: done")', timeout=90_000
    )


def canvas_point(page, x: float, y: float) -> tuple[float, float]:
    box = page.locator('[data-testid="canvas"]').bounding_box()
    return box["x"] + x, box["y"] + y


def node(page, node_id: str):
    return page.locator(f'[data-testid="canvas"] [data-id="{node_id}"]')

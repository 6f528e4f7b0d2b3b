"""The viser scene in headless Debian chromium: the Puma is drawn, and follows the simulation.

Starts the real driver with its viser viewer on a free port, opens the page
with playwright, waits until the link colour appears, saves
artifacts/viser.png, then turns joint 1 through the RSI and checks that the
orange region changed (the scene is fed from the simulation, not static).
"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from robot_sim.rsi import Rsi
from robot_sim.viewer.scene import LINK_RGB
from tests.conftest import free_port as _free_port

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "artifacts"
CHROMIUM = os.environ.get("RTM_CHROMIUM", "/usr/bin/chromium")
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--use-gl=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
VIEW = {"width": 1000, "height": 700}


@pytest.fixture(scope="module")
def viser_driver() -> Iterator[tuple[str, int]]:
    sock = os.path.join(tempfile.mkdtemp(prefix="rtm-puma-", dir="/tmp"), "d.sock")
    port = _free_port()
    proc = subprocess.Popen(
        [
            *(sys.executable, "-m", "robot_sim.driver", "--socket", sock),
            *("--viser-port", str(port), "--realtime-factor", "1"),
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    ready, _, _ = select.select([proc.stdout], [], [], 120)
    line = proc.stdout.readline() if ready else ""
    if "ready" not in line:
        proc.kill()
        _, err = proc.communicate()
        pytest.fail(f"driver with viewer did not get ready: {line!r} {err[-2000:]}")
    assert f"http://127.0.0.1:{port}/" in line
    yield sock, port
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=30)
    assert proc.returncode == 0
    assert not os.path.exists(sock)


@pytest.fixture(scope="module")
def viser_browser() -> Iterator[object]:
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.fail("playwright is not installed: pip install playwright==1.66.0")
    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} not found: apt-get install -y chromium")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


def link_mask(png: bytes) -> np.ndarray:
    """Pixels of the link colour under any shading: orange hue, not grey, not yellow."""
    import imageio.v3 as iio

    img = iio.imread(png, extension=".png")[..., :3].astype(float)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    ratio_g = LINK_RGB[1] / LINK_RGB[0]  # ~0.46 for the chosen orange
    mask = (r > 80) & (g > (ratio_g - 0.22) * r) & (g < (ratio_g + 0.25) * r) & (b < 0.35 * g + 6)
    # Leave out viser's own widgets: the control panel (right) and the axes gizmo.
    mask[:, int(VIEW["width"] * 0.65) :] = False
    mask[-90:, :90] = False
    return mask


def test_the_puma_is_drawn_and_moves(viser_driver, viser_browser) -> None:
    sock, port = viser_driver
    page = viser_browser.new_page(viewport=VIEW)
    try:
        page.goto(f"http://127.0.0.1:{port}/")
        page.wait_for_selector("canvas", timeout=60_000)
        # Hide the "software WebGL" toast (its accent bar is orange too).
        page.add_style_tag(content=".mantine-Notifications-root{display:none !important}")
        deadline = time.monotonic() + 90
        mask = np.zeros((1, 1), bool)
        while time.monotonic() < deadline:
            shot = page.screenshot()
            mask = link_mask(shot)
            if mask.sum() > 800:
                break
            page.wait_for_timeout(500)
        ARTIFACTS.mkdir(exist_ok=True)
        (ARTIFACTS / "viser.png").write_bytes(shot)
        assert mask.sum() > 800, "no robot-coloured region in artifacts/viser.png"
        ys, xs = np.nonzero(mask)
        assert ys.max() - ys.min() > 60 and xs.max() - xs.min() > 40  # an arm, not a speck

        rsi = Rsi(sock)
        q = rsi.state()["home_q_rad"]
        q[0] += 0.9
        rsi.set_label("screenshot test")
        rsi.move_joints(q, 0.8)
        assert rsi.wait(10)["state"] == "done"
        changed = 0.0
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and changed < 0.1:
            page.wait_for_timeout(500)
            shot2 = page.screenshot()
            m2 = link_mask(shot2)
            # Share of the robot's pixels (in either picture) that changed:
            # the pedestal stays, the arm swings about joint 1.
            changed = float((mask ^ m2).sum() / max((mask | m2).sum(), 1))
        (ARTIFACTS / "viser_moved.png").write_bytes(shot2)
        assert changed >= 0.1, f"the drawn arm did not follow joint 1 ({changed:.0%} changed)"
    finally:
        page.close()

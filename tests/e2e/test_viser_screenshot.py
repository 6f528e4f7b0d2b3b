"""The viser scene in headless Debian chromium: the Puma is drawn, and follows the simulation.

Starts the real driver with its viser viewer on a free port, opens the page
with playwright, waits until the link colour appears, saves
artifacts/viser.png, then turns joint 1 through the RSI and checks that the
orange region changed (the scene is fed from the simulation, not static).
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import pytest

from robot_sim.rsi import Rsi
from robot_sim.viewer.scene import LINK_RGB
from tests.conftest import free_port, puma_driver
from tests.e2e.conftest import ARTIFACTS, WEBGL_ARGS, launch_chromium

VIEW = {"width": 1000, "height": 700}


@pytest.fixture(scope="module")
def viser_driver() -> Iterator[tuple[str, int]]:
    port = free_port()
    with puma_driver(
        "--viser-port", str(port), seed=None, realtime_factor=1, viewer=True, timeout_s=120
    ) as drv:
        assert f"http://127.0.0.1:{port}/" in drv.wait_line("ready", 0)
        yield drv.socket, port


@pytest.fixture(scope="module")
def viser_browser() -> Iterator[object]:
    yield from launch_chromium(WEBGL_ARGS)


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

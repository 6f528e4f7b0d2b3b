"""What ``rtm serve`` prints once it is ready: the editor's address (with
the demo net open when the examples are loaded) and the address of the 3D
scene of the simulated Puma, each only once it answers, so a user can click
the first line printed and find a page."""

from __future__ import annotations

import json
import threading
import time
import urllib.error
import urllib.request
from collections.abc import Callable

DEMO_NET = "puma_pick_and_place"
WAIT_S = 180.0
POLL_S = 0.25


def _get(url: str, token: str | None, timeout: float = 2.0) -> bytes | None:
    """The body of GET url, or None while it does not answer 2xx."""
    req = urllib.request.Request(url)
    if token:
        req.add_header("Authorization", f"Bearer {token}")
    try:
        with urllib.request.urlopen(req, timeout=timeout) as r:
            return r.read() if 200 <= r.status < 300 else None
    except (urllib.error.URLError, ConnectionError, TimeoutError, OSError):
        return None


def _wait(url: str, token: str | None, deadline: float) -> bytes | None:
    while time.monotonic() < deadline:
        body = _get(url, token)
        if body is not None:
            return body
        time.sleep(POLL_S)
    return None


def _viser_url(body: bytes | None) -> str | None:
    try:
        return json.loads(body or b"{}").get("viser_url")
    except (ValueError, AttributeError):
        return None


def announce(
    base: str,
    token: str | None = None,
    *,
    robot: bool = True,
    out: Callable[[str], None] = lambda s: print(s, flush=True),
    wait_s: float = WAIT_S,
) -> None:
    """Print the editor URL once /api/health answers, then the 3D scene URL once it answers too.

    ``base`` is the service's address with a trailing slash; ``robot`` False
    (``--no-robot``) says at once that there is no scene.
    """
    deadline = time.monotonic() + wait_s
    health = f"{base}api/health"
    body = _wait(health, token, deadline)
    if body is None:
        out(f"rtm serve: the service did not answer {health} in {wait_s:.0f} s")
        return
    demo = _get(f"{base}api/nets/{DEMO_NET}", token) is not None
    out(f"rtm serve: editor {base}#net={DEMO_NET}" if demo else f"rtm serve: editor {base}")
    if not robot:
        out("rtm serve: no 3D scene (started with --no-robot)")
        return
    # The scene comes up with the robot's driver, after the service: ask until health names it.
    viser = _viser_url(body)
    while viser is None and time.monotonic() < deadline:
        time.sleep(POLL_S * 4)
        viser = _viser_url(_get(health, token))
    if viser is None or _wait(viser, None, deadline) is None:
        out(f"rtm serve: the 3D scene did not answer in {wait_s:.0f} s")
        return
    out(f"rtm serve: 3D scene {viser}")


def announce_in_background(base: str, token: str | None, robot: bool) -> threading.Thread:
    """Run announce in a daemon thread (the server runs in the main one)."""
    t = threading.Thread(
        target=announce,
        args=(base, token),
        kwargs={"robot": robot},
        name="rtm-announce",
        daemon=True,
    )
    t.start()
    return t

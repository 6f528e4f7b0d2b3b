"""The viser scene of the Puma workcell (a browser 3D view, 127.0.0.1 by default).

Handles are created on the first frame from :func:`scene_primitives` and
then only moved: each frame sets every handle's position and orientation
inside one ``server.atomic()`` block, so a browser never shows half a frame
(viser batches the messages of an atomic block). Frames arriving faster
than ``max_rate_hz`` are dropped (the driver sends 30 per simulated second,
which may be far more per wall second when it runs unpaced).
"""

from __future__ import annotations

import contextlib
import sys
import time

import viser

from robot_sim.viewer import SceneState
from robot_sim.viewer.scene import Primitive, scene_primitives


class ViserViewer:
    """A :class:`~robot_sim.viewer.SceneViewer` drawing into a viser server.

    Args:
        host: Interface to bind (127.0.0.1: local only).
        port: TCP port (0 picks a free one; see :attr:`port`).
        max_rate_hz: Highest frame rate sent to browsers.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8080, max_rate_hz: float = 60.0):
        # viser prints a banner on stdout; the driver's stdout carries only
        # its "ready" line, so the banner goes to stderr.
        with contextlib.redirect_stdout(sys.stderr):
            self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.port = int(self.server.get_port())
        self.min_period_s = 1.0 / max_rate_hz
        self._last_wall = -1.0
        self._handles: dict[str, viser.SceneNodeHandle] = {}
        self._label_text: str | None = None
        scene = self.server.scene
        # No HDRI download: the first frame renders at once, offline too.
        scene.configure_environment_map(hdri=None)
        scene.set_up_direction("+z")
        # Without an environment map the sides away from the default lights
        # render black; an ambient term keeps the links recognisably orange.
        scene.add_light_ambient("/ambient", intensity=0.9)
        scene.add_grid("/floor", width=3.0, height=3.0, cell_size=0.25, section_size=1.0)
        cam = self.server.initial_camera
        cam.position = (1.55, -1.35, 1.15)
        cam.look_at = (0.35, 0.0, 0.5)
        # The scene is the point (and it is often embedded in the monitor's
        # narrow frame): start with viser's control panel folded away.
        self.server.gui.main_panel.minimize()

    def _create(self, p: Primitive) -> viser.SceneNodeHandle:
        scene = self.server.scene
        if p.kind == "box":
            return scene.add_box(
                p.name, color=p.color, dimensions=p.size, position=p.position, wxyz=p.wxyz
            )
        if p.kind == "sphere":
            return scene.add_icosphere(p.name, radius=p.size[0], color=p.color, position=p.position)
        if p.kind == "frame":
            return scene.add_frame(
                p.name, axes_length=0.08, axes_radius=0.004, position=p.position, wxyz=p.wxyz
            )
        return scene.add_label(p.name, p.text or " ", position=p.position)

    def update(self, state: SceneState) -> None:
        """Draw one frame (dropped when it comes sooner than ``1 / max_rate_hz``)."""
        now = time.monotonic()
        if now - self._last_wall < self.min_period_s:
            return
        self._last_wall = now
        prims = scene_primitives(state)
        atomic = getattr(self.server, "atomic", None)
        with atomic() if atomic is not None else contextlib.nullcontext():
            seen = set()
            for p in prims:
                seen.add(p.name)
                h = self._handles.get(p.name)
                if h is None:
                    self._handles[p.name] = self._create(p)
                    if p.kind == "label":
                        self._label_text = p.text
                    continue
                if p.kind == "label":
                    if p.text != self._label_text:
                        h.text = p.text or " "
                        self._label_text = p.text
                    continue
                h.position = p.position
                h.wxyz = p.wxyz
                if p.kind == "box" and tuple(h.dimensions) != tuple(p.size):
                    h.dimensions = p.size
            for name in [n for n in self._handles if n not in seen]:
                self._handles.pop(name).remove()

    def close(self) -> None:
        """Stop the viser server."""
        with contextlib.redirect_stdout(sys.stderr):
            self.server.stop()

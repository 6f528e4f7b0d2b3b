"""Scene viewers of the simulated Puma: one interface, a viser scene and a headless twin.

The driver builds a :class:`SceneState` from the simulation (at 30 Hz of
simulated time, and after every gripper, label or workcell change) and hands
it to a :class:`SceneViewer`. :func:`~robot_sim.viewer.scene.scene_primitives`
turns a state into the boxes and spheres both viewers show, so the recording
twin records exactly what the browser would draw.

``ViserViewer`` lives in :mod:`robot_sim.viewer.viser_viewer` and is imported
only when a viser scene is wanted (viser is a heavy import).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from robot_sim.viewer.scene import Primitive, scene_primitives


@dataclass(frozen=True)
class SceneState:
    """One frame of the workcell, in the world frame (metres).

    Attributes:
        t_s: Simulated time.
        T_world_links: Link frames (n + 1, 4, 4): index 0 the base, i the
            frame at the end of link i (standard DH, Corke 2017 eq. 7.4).
        d_m: DH offsets d_i (drawn along z_{i-1}).
        a_m: DH lengths a_i (drawn along x_i).
        T_world_tcp: Tool centre point.
        gripper_width_m: Jaw opening.
        objects: (name, T_world_obj, size_m) per object.
        table: (height_m, x_range_m, y_range_m).
        targets: Named target frames (e.g. "place", "located").
        label: The primitive action now running.
    """

    t_s: float
    T_world_links: np.ndarray
    d_m: tuple[float, ...]
    a_m: tuple[float, ...]
    T_world_tcp: np.ndarray
    gripper_width_m: float
    objects: tuple[tuple[str, np.ndarray, tuple[float, float, float]], ...]
    table: tuple[float, tuple[float, float], tuple[float, float]]
    targets: dict[str, np.ndarray] = field(default_factory=dict)
    label: str = ""


class SceneViewer(Protocol):
    """What the driver needs of a viewer."""

    def update(self, state: SceneState) -> None:
        """Show one frame (may drop frames to cap its own rate)."""
        ...

    def close(self) -> None:
        """Release the viewer (stop its server)."""
        ...


class RecordingViewer:
    """Headless viewer: keeps the frames (state and primitives) for tests.

    Args:
        keep: Most recent frames kept (older ones are dropped).
    """

    def __init__(self, keep: int = 10_000) -> None:
        self.keep = keep
        self.frames: list[tuple[SceneState, list[Primitive]]] = []
        self.updates = 0
        self.closed = False

    def update(self, state: SceneState) -> None:
        """Record the state with the primitives a viser scene would draw."""
        self.updates += 1
        self.frames.append((state, scene_primitives(state)))
        if len(self.frames) > self.keep:
            del self.frames[: len(self.frames) - self.keep]

    def close(self) -> None:
        """Mark closed."""
        self.closed = True


__all__ = ["Primitive", "RecordingViewer", "SceneState", "SceneViewer", "scene_primitives"]

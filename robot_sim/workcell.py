"""The workcell: a table, objects on it and a parallel gripper on the Puma.

Geometry is kept deliberately simple and explicit: objects are boxes with a
pose ``T_world_obj`` (4, 4) whose origin is the box centre; the table top is
an axis-aligned rectangle at ``height_m``. The gripper's tool centre point
(TCP) is ``T_world_base @ T_base_ee @ T_ee_tcp``.

Grasp rule: closing the gripper grasps the nearest object whose centre lies
within ``tolerance_m`` of the TCP and whose width across the jaws (its
smaller horizontal size) fits the opening; the jaws then rest at that width
and the object follows the TCP rigidly (its pose relative to the TCP is
frozen at the grasp). Opening releases it: it drops vertically onto the
table top when above the table, else onto the floor (z = 0), keeping only
its rotation about the vertical (it lands flat).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from robot_sim.errors import RobotSimError


def _pose(T: Any, name: str) -> np.ndarray:
    arr = np.array(T, dtype=float)
    if arr.shape != (4, 4) or not np.all(np.isfinite(arr)):
        raise RobotSimError(name, "expected a finite (4, 4) homogeneous transform")
    return arr


def translation(x_m: float, y_m: float, z_m: float) -> np.ndarray:
    """Pure translation transform."""
    T = np.eye(4)
    T[:3, 3] = (x_m, y_m, z_m)
    return T


@dataclass(frozen=True)
class Table:
    """An axis-aligned table top in the world frame.

    Attributes:
        height_m: Height of the top surface.
        x_range_m: (min, max) extent along world x.
        y_range_m: (min, max) extent along world y.
    """

    height_m: float
    x_range_m: tuple[float, float]
    y_range_m: tuple[float, float]

    def __post_init__(self) -> None:
        if not (math.isfinite(self.height_m) and self.height_m >= 0):
            raise RobotSimError("table.height_m", "must be a non-negative finite height")
        for name, (lo, hi) in (("x_range_m", self.x_range_m), ("y_range_m", self.y_range_m)):
            if not lo < hi:
                raise RobotSimError(f"table.{name}", "must be (min, max) with min < max")

    def covers(self, x_m: float, y_m: float) -> bool:
        """True when (x, y) lies over the table top."""
        return (
            self.x_range_m[0] <= x_m <= self.x_range_m[1]
            and self.y_range_m[0] <= y_m <= self.y_range_m[1]
        )


@dataclass
class WorkObject:
    """A box-shaped object.

    Attributes:
        name: Unique name.
        T_world_obj: Pose of the box centre (4, 4).
        size_m: Box edge lengths along its own x, y, z.
    """

    name: str
    T_world_obj: np.ndarray
    size_m: tuple[float, float, float]

    def __post_init__(self) -> None:
        self.T_world_obj = _pose(self.T_world_obj, f"object {self.name!r} T_world_obj")
        if len(self.size_m) != 3 or not all(s > 0 and math.isfinite(s) for s in self.size_m):
            raise RobotSimError(f"object {self.name!r} size_m", "needs three positive sizes")

    @property
    def position_m(self) -> np.ndarray:
        """Centre position in the world."""
        return self.T_world_obj[:3, 3].copy()


@dataclass
class Gripper:
    """A parallel-jaw gripper.

    Attributes:
        max_width_m: Full opening.
        tolerance_m: Largest TCP-to-object-centre distance that still grasps.
        width_m: Current jaw opening.
        held: Name of the held object, if any.
    """

    max_width_m: float = 0.08
    tolerance_m: float = 0.01
    width_m: float = 0.08
    held: str | None = None
    T_tcp_obj: np.ndarray | None = field(default=None, repr=False)

    @property
    def closed(self) -> bool:
        """True when the jaws are not fully open."""
        return self.width_m < self.max_width_m


class Workcell:
    """Table, objects and the gripper attached to the robot flange.

    Args:
        table: The table.
        objects: Initial objects (unique names).
        gripper: The gripper (default 8 cm opening, 1 cm tolerance).
        T_world_base: Robot base pose in the world (default identity).
        T_ee_tcp: Flange to tool centre point (default 10 cm along the
            flange z axis).
    """

    def __init__(
        self,
        table: Table,
        objects: list[WorkObject] | None = None,
        gripper: Gripper | None = None,
        T_world_base: Any | None = None,
        T_ee_tcp: Any | None = None,
    ) -> None:
        self.table = table
        self.objects: dict[str, WorkObject] = {}
        for obj in objects or []:
            self.add(obj)
        self.gripper = gripper if gripper is not None else Gripper()
        self.T_world_base = (
            np.eye(4) if T_world_base is None else _pose(T_world_base, "T_world_base")
        )
        self.T_ee_tcp = (
            translation(0.0, 0.0, 0.10) if T_ee_tcp is None else _pose(T_ee_tcp, "T_ee_tcp")
        )
        self._T_world_tcp = self.T_world_base @ self.T_ee_tcp

    def add(self, obj: WorkObject) -> None:
        """Add an object; names must be unique."""
        if obj.name in self.objects:
            raise RobotSimError(f"object {obj.name!r}", "an object with this name already exists")
        self.objects[obj.name] = obj

    def tcp_pose(self, T_base_ee: Any) -> np.ndarray:
        """World pose of the TCP for a flange pose."""
        return self.T_world_base @ _pose(T_base_ee, "T_base_ee") @ self.T_ee_tcp

    def update(self, T_base_ee: Any) -> None:
        """Move the TCP; a held object follows it rigidly."""
        self._T_world_tcp = self.tcp_pose(T_base_ee)
        g = self.gripper
        if g.held is not None and g.T_tcp_obj is not None:
            self.objects[g.held].T_world_obj = self._T_world_tcp @ g.T_tcp_obj

    def close_gripper(self, T_base_ee: Any | None = None) -> str | None:
        """Close the jaws; grasp an object within tolerance of the TCP.

        Args:
            T_base_ee: Current flange pose (updates the TCP first when given).

        Returns:
            The grasped object's name, or None (jaws closed on nothing).
        """
        if T_base_ee is not None:
            self.update(T_base_ee)
        g = self.gripper
        if g.held is not None:
            return g.held
        tcp = self._T_world_tcp[:3, 3]
        best: tuple[float, WorkObject] | None = None
        for obj in self.objects.values():
            dist = float(np.linalg.norm(obj.position_m - tcp))
            width = min(obj.size_m[0], obj.size_m[1])
            if (
                dist <= g.tolerance_m
                and width <= g.max_width_m
                and (best is None or dist < best[0])
            ):
                best = (dist, obj)
        if best is None:
            g.width_m = 0.0
            return None
        obj = best[1]
        g.held = obj.name
        g.width_m = min(obj.size_m[0], obj.size_m[1])
        g.T_tcp_obj = np.linalg.inv(self._T_world_tcp) @ obj.T_world_obj
        return obj.name

    def open_gripper(self) -> str | None:
        """Open the jaws; a held object drops onto the table (or the floor).

        Returns:
            The released object's name, or None.
        """
        g = self.gripper
        g.width_m = g.max_width_m
        name = g.held
        g.held = None
        g.T_tcp_obj = None
        if name is None:
            return None
        obj = self.objects[name]
        x, y = obj.T_world_obj[0, 3], obj.T_world_obj[1, 3]
        support = self.table.height_m if self.table.covers(x, y) else 0.0
        R = obj.T_world_obj[:3, :3]
        yaw = math.atan2(R[1, 0], R[0, 0])
        T = np.eye(4)
        T[:2, :2] = [[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]]
        T[:3, 3] = (x, y, support + obj.size_m[2] / 2.0)
        obj.T_world_obj = T
        return name

"""The workcell as drawing primitives: the Puma from boxes along its DH frames.

Standard DH (Corke 2017, eq. 7.4) moves from frame i-1 to frame i by
``Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``: the link is the offset d_i along
z_{i-1} followed by the length a_i along x_i. Each non-zero piece becomes a
box from one point to the next; spheres mark the joint axes. No meshes, so
no licence questions, and the drawing is exactly the kinematic model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from robot_sim.viewer import SceneState

LINK_RGB = (240, 110, 10)
"""Robot link colour (a saturated orange the screenshot test looks for)."""
JOINT_RGB = (55, 55, 65)
GRIPPER_RGB = (90, 90, 100)
TABLE_RGB = (170, 160, 140)
OBJECT_RGB = (30, 90, 220)


@dataclass(frozen=True)
class Primitive:
    """One drawable thing.

    Attributes:
        name: Scene path, e.g. "/robot/link2a".
        kind: "box", "sphere", "frame" or "label".
        size: Box edge lengths (3,) or (radius,) for a sphere; () otherwise.
        color: RGB 0..255.
        position: Centre in the world.
        wxyz: Orientation quaternion (scalar first).
        text: Label text.
    """

    name: str
    kind: str
    size: tuple[float, ...]
    color: tuple[int, int, int]
    position: tuple[float, float, float]
    wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    text: str = ""


def quat_wxyz(R: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of a rotation matrix.

    Shepperd's method (Shepperd, "Quaternion from rotation matrix", J.
    Guidance and Control 1(3), 1978): branch on the largest of the trace and
    the diagonal for numerical safety; w >= 0.

    Example:
        >>> [round(v, 6) for v in quat_wxyz(np.diag([1.0, -1.0, -1.0]))]
        [0.0, 1.0, 0.0, 0.0]
    """
    m = np.asarray(R, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > max(m[0, 0], m[1, 1], m[2, 2]):
        s = 2.0 * math.sqrt(1.0 + tr)
        q = (0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s)
    elif m[0, 0] >= m[1, 1] and m[0, 0] >= m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = ((m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s)
    elif m[1, 1] >= m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = ((m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = ((m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s)
    w, x, y, z = q
    if w < 0:
        w, x, y, z = -w, -x, -y, -z
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return (float(w / n), float(x / n), float(y / n), float(z / n))


def _z_to(u: np.ndarray) -> np.ndarray:
    # A rotation whose z axis is the unit vector u (any twist about it).
    helper = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, u)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(u, x), u])


def _tup(v: np.ndarray) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def segment_box(
    name: str, p0: np.ndarray, p1: np.ndarray, width_m: float, color: tuple[int, int, int]
) -> Primitive:
    """A square-section box from p0 to p1 (its local z along the segment)."""
    d = np.asarray(p1, float) - np.asarray(p0, float)
    length = float(np.linalg.norm(d))
    R = _z_to(d / length)
    return Primitive(
        name,
        "box",
        (width_m, width_m, length),
        color,
        _tup((np.asarray(p0) + np.asarray(p1)) / 2.0),
        quat_wxyz(R),
    )


def link_segments(state: SceneState) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The DH pieces of every link: (name, start, end) in the world."""
    F = state.T_world_links
    out: list[tuple[str, np.ndarray, np.ndarray]] = []
    for i in range(1, F.shape[0]):
        p_prev = F[i - 1][:3, 3]
        p_mid = p_prev + state.d_m[i - 1] * F[i - 1][:3, 2]
        p_i = F[i][:3, 3]
        if abs(state.d_m[i - 1]) > 1e-6:
            out.append((f"link{i}d", p_prev, p_mid))
        if abs(state.a_m[i - 1]) > 1e-6:
            out.append((f"link{i}a", p_mid, p_i))
    return out


def scene_primitives(state: SceneState) -> list[Primitive]:
    """Everything a viewer draws for one frame (names are stable across frames)."""
    prims: list[Primitive] = []
    h, (x0, x1), (y0, y1) = state.table
    prims.append(
        Primitive(
            "/table",
            "box",
            (x1 - x0, y1 - y0, 0.04),
            TABLE_RGB,
            ((x0 + x1) / 2, (y0 + y1) / 2, h - 0.02),
        )
    )
    for i, (lx, ly) in enumerate(((x0, y0), (x0, y1), (x1, y0), (x1, y1))):
        leg = (lx + (0.03 if lx == x0 else -0.03), ly + (0.03 if ly == y0 else -0.03))
        prims.append(
            Primitive(
                f"/table_leg{i}", "box", (0.04, 0.04, h - 0.04), TABLE_RGB, (*leg, (h - 0.04) / 2)
            )
        )
    for name, p0, p1 in link_segments(state):
        width = 0.16 if name == "link1d" else (0.11 if name[4] in "123" else 0.07)
        prims.append(segment_box(f"/robot/{name}", p0, p1, width, LINK_RGB))
    F = state.T_world_links
    for i in range(1, F.shape[0]):
        r = 0.075 if i <= 3 else 0.045
        prims.append(
            Primitive(f"/robot/joint{i}", "sphere", (r,), JOINT_RGB, _tup(F[i - 1][:3, 3]))
        )
    T = state.T_world_tcp
    R, p = T[:3, :3], T[:3, 3]
    q = quat_wxyz(R)
    prims.append(
        Primitive(
            "/robot/palm", "box", (0.03, 0.11, 0.02), GRIPPER_RGB, _tup(p - 0.07 * R[:, 2]), q
        )
    )
    for side, sign in (("left", 1.0), ("right", -1.0)):
        c = p + sign * (state.gripper_width_m / 2 + 0.006) * R[:, 1] - 0.03 * R[:, 2]
        prims.append(
            Primitive(f"/robot/finger_{side}", "box", (0.02, 0.012, 0.07), GRIPPER_RGB, _tup(c), q)
        )
    for name, T_obj, size in state.objects:
        prims.append(
            Primitive(
                f"/objects/{name}",
                "box",
                tuple(size),
                OBJECT_RGB,
                _tup(T_obj[:3, 3]),
                quat_wxyz(T_obj[:3, :3]),
            )
        )
    for name, T_t in state.targets.items():
        prims.append(
            Primitive(
                f"/targets/{name}", "frame", (), (0, 0, 0), _tup(T_t[:3, 3]), quat_wxyz(T_t[:3, :3])
            )
        )
    prims.append(Primitive("/label", "label", (), (0, 0, 0), (0.0, 0.0, 1.45), text=state.label))
    return prims

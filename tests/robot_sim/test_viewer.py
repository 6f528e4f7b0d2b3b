"""The scene drawn from the DH frames: geometry of the primitives, quaternions, recording twin."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from robot_sim import link_frames, puma560_model
from robot_sim.driver import PumaDriver
from robot_sim.viewer import RecordingViewer, SceneState
from robot_sim.viewer.scene import LINK_RGB, link_segments, quat_wxyz, scene_primitives, segment_box

MODEL = puma560_model()


def rot_of_quat(w: float, x: float, y: float, z: float) -> np.ndarray:
    """Rotation matrix of a unit quaternion (Hamilton convention), written out."""
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q @ np.diag(np.sign(np.diag(r)))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def test_quaternion_round_trip_on_random_and_edge_rotations() -> None:
    rng = np.random.default_rng(0)
    rots = [random_rotation(rng) for _ in range(200)]
    rots += [
        np.eye(3),
        np.diag([1.0, -1.0, -1.0]),
        np.diag([-1.0, 1.0, -1.0]),
        np.diag([-1.0, -1.0, 1.0]),
    ]
    for R in rots:
        q = quat_wxyz(R)
        assert math.isclose(sum(v * v for v in q), 1.0, rel_tol=1e-12)
        assert q[0] >= 0
        np.testing.assert_allclose(rot_of_quat(*q), R, atol=1e-12)


def test_segment_box_spans_its_two_points() -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        p0, p1 = rng.normal(size=3), rng.normal(size=3)
        b = segment_box("/s", p0, p1, 0.05, LINK_RGB)
        R = rot_of_quat(*b.wxyz)
        half = R @ np.array([0.0, 0.0, b.size[2] / 2])
        ends = {tuple(np.round(np.array(b.position) + s * half, 9)) for s in (1, -1)}
        assert ends == {tuple(np.round(p0, 9)), tuple(np.round(p1, 9))}
        assert b.size[:2] == (0.05, 0.05)


def state_at(q: np.ndarray) -> SceneState:
    F = link_frames(MODEL, q)
    T_tcp = F[-1].copy()
    T_tcp[:3, 3] += 0.10 * F[-1][:3, 2]
    return SceneState(
        t_s=0.0,
        T_world_links=F,
        d_m=tuple(MODEL.d_m),
        a_m=tuple(MODEL.a_m),
        T_world_tcp=T_tcp,
        gripper_width_m=0.08,
        objects=(("box", np.eye(4), (0.04, 0.04, 0.06)),),
        table=(0.3, (0.2, 0.9), (-0.5, 0.5)),
        targets={"place": np.eye(4)},
        label="grasp",
    )


@pytest.mark.parametrize("pose", ["qz", "qr", "qs"])
def test_links_chain_from_base_to_flange_along_the_dh_frames(pose: str) -> None:
    q = MODEL.poses[pose]
    st = state_at(q)
    segs = link_segments(st)
    F = st.T_world_links
    # Consecutive pieces touch, start at the base and end at the flange.
    np.testing.assert_allclose(segs[0][1], F[0][:3, 3], atol=1e-12)
    np.testing.assert_allclose(segs[-1][2], F[-2][:3, 3] + MODEL.d_m[5] * F[-2][:3, 2], atol=1e-12)
    for (_, _, end), (_, start, _) in itertools.pairwise(segs):
        np.testing.assert_allclose(end, start, atol=1e-12)
    # Every piece is d_i along z_{i-1} or a_i along x_i (Corke 2017 eq. 7.4).
    lengths = sorted(round(float(np.linalg.norm(b - a)), 9) for _, a, b in segs)
    expected = sorted(round(abs(v), 9) for v in (*MODEL.d_m, *MODEL.a_m) if abs(v) > 1e-6)
    assert lengths == expected
    # The joint spheres sit on the frame origins.
    prims = {p.name: p for p in scene_primitives(st)}
    for i in range(1, 7):
        np.testing.assert_allclose(prims[f"/robot/joint{i}"].position, F[i - 1][:3, 3], atol=1e-12)


def test_gripper_fingers_open_to_the_jaw_width() -> None:
    st = state_at(MODEL.poses["qz"])
    for width in (0.08, 0.04, 0.0):
        st2 = SceneState(**{**st.__dict__, "gripper_width_m": width})
        prims = {p.name: p for p in scene_primitives(st2)}
        gap = np.linalg.norm(
            np.array(prims["/robot/finger_left"].position)
            - np.array(prims["/robot/finger_right"].position)
        )
        assert gap == pytest.approx(width + 0.012)


def test_primitive_names_are_stable_and_label_shown() -> None:
    a = scene_primitives(state_at(MODEL.poses["qz"]))
    b = scene_primitives(state_at(MODEL.poses["qr"]))
    assert [p.name for p in a] == [p.name for p in b]
    label = next(p for p in a if p.kind == "label")
    assert label.text == "grasp"
    # d1, a2, d3, a3, d4: the Puma's non-zero DH pieces.
    assert sum(1 for p in a if p.color == LINK_RGB) == 5


def test_recording_viewer_records_and_drops_old_frames() -> None:
    v = RecordingViewer(keep=3)
    for k in range(5):
        v.update(SceneState(**{**state_at(MODEL.poses["qz"]).__dict__, "t_s": float(k)}))
    assert v.updates == 5 and [s.t_s for s, _ in v.frames] == [2.0, 3.0, 4.0]
    v.close()
    assert v.closed


def test_driver_closes_its_viewer_on_stop() -> None:
    v = RecordingViewer()
    d = PumaDriver(realtime_factor=0, viewer=v)
    d.start()
    d.op_set_label("home")
    d.op_wait_sim(0.1)
    d.stop()
    assert v.closed
    assert any(s.label == "home" for s, _ in v.frames)


def test_scene_docstring_examples() -> None:
    import doctest

    import robot_sim.viewer.scene

    result = doctest.testmod(robot_sim.viewer.scene)
    assert result.attempted > 0 and result.failed == 0

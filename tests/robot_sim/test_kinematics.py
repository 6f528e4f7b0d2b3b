"""Forward kinematics, Jacobian and analytic IK of the Puma 560."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robot_sim import IK_CONFIGS, Puma560, RobotSimError, ikine_puma_config, jacob0, link_frames
from robot_sim.puma560 import PEDESTAL_HEIGHT_M

ROBOT = Puma560()
MODEL = ROBOT.model
A2, A3, D3, D4 = 0.4318, 0.0203, 0.15005, 0.4318
D1 = PEDESTAL_HEIGHT_M


def _dh_chain(q: np.ndarray) -> np.ndarray:
    """Independent FK: explicit elementary transforms Rz Tz Tx Rx multiplied out."""

    def rz(t: float) -> np.ndarray:
        c, s = math.cos(t), math.sin(t)
        return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])

    def rx(t: float) -> np.ndarray:
        c, s = math.cos(t), math.sin(t)
        return np.array([[1.0, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])

    def tr(x: float, y: float, z: float) -> np.ndarray:
        T = np.eye(4)
        T[:3, 3] = (x, y, z)
        return T

    a = [0, A2, A3, 0, 0, 0]
    d = [D1, 0, D3, D4, 0, 0]
    al = [math.pi / 2, 0, -math.pi / 2, math.pi / 2, -math.pi / 2, 0]
    T = np.eye(4)
    for i in range(6):
        T = T @ rz(q[i]) @ tr(0, 0, d[i]) @ tr(a[i], 0, 0) @ rx(al[i])
    return T


def test_pedestal_is_the_toolbox_26_45_inches() -> None:
    assert pytest.approx(0.672, abs=5e-4) == D1


def test_named_poses_are_fresh_copies_of_the_model_and_read_only() -> None:
    # The poses of the Robotics Toolbox model (roboticstoolbox/models/DH/Puma560.py), in degrees.
    published = {"qz": [0] * 6, "qr": [0, 90, -90, 0, 0, 0], "qs": [0, 0, -90, 0, 0, 0]}
    published["qn"] = [0, 45, 180, 0, 45, 0]
    for name, degrees in published.items():
        q = getattr(ROBOT, name)
        np.testing.assert_allclose(np.degrees(q), degrees, atol=1e-12)
        q[0] = 1.0  # the caller's copy, not the model's pose
        assert getattr(ROBOT, name)[0] == 0.0 == MODEL.poses[name][0]
    with pytest.raises(AttributeError, match="qr"):
        ROBOT.qr = np.zeros(6)


def test_fkine_qz_from_link_lengths() -> None:
    # Zero angles, "L" shape: upper arm a2 and offset a3 along x, the shoulder
    # offset d3 towards -y, the forearm d4 straight up from the shoulder
    # height d1. The MATLAB Toolbox prints [0.4521, -0.15, 0.4318] without the
    # pedestal; with d1 = 0.672 the height is d1 + d4.
    T = ROBOT.fkine(ROBOT.qz)
    np.testing.assert_allclose(T[:3, 3], [A2 + A3, -D3, D1 + D4], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(T[:3, 3], [0.4521, -0.15005, 0.4318 + D1], atol=1e-4)


def test_fkine_qs_and_qr_from_geometry() -> None:
    # qs: forearm stretched along x, a3 now points down; tool z along base x.
    T = ROBOT.fkine(ROBOT.qs)
    np.testing.assert_allclose(T[:3, 3], [A2 + D4, -D3, D1 - A3], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-12)
    # qr: upper arm and forearm vertical, a3 offset forward along x.
    T = ROBOT.fkine(ROBOT.qr)
    np.testing.assert_allclose(T[:3, 3], [A3, -D3, D1 + A2 + D4], atol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_fkine_matches_explicit_chain(seed: int) -> None:
    q = np.random.default_rng(seed).uniform(-3, 3, 6)
    np.testing.assert_allclose(ROBOT.fkine(q), _dh_chain(q), atol=1e-12)
    frames = link_frames(MODEL, q)
    assert frames.shape == (7, 4, 4)
    np.testing.assert_allclose(frames[0], np.eye(4))


def _rot_vec(R: np.ndarray) -> np.ndarray:
    th = math.acos(np.clip((np.trace(R) - 1) / 2, -1, 1))
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return w / 2 if th < 1e-12 else th / (2 * math.sin(th)) * w


@pytest.mark.parametrize("seed", range(4))
def test_jacobian_matches_finite_differences(seed: int) -> None:
    q = np.random.default_rng(10 + seed).uniform(-2, 2, 6)
    J = jacob0(MODEL, q)
    h = 1e-6
    T0 = _dh_chain(q)
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = h
        Tp, Tm = _dh_chain(q + dq), _dh_chain(q - dq)
        v = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        w = (_rot_vec(Tp[:3, :3] @ T0[:3, :3].T) - _rot_vec(Tm[:3, :3] @ T0[:3, :3].T)) / (2 * h)
        np.testing.assert_allclose(J[:3, i], v, atol=1e-7)
        np.testing.assert_allclose(J[3:, i], w, atol=1e-7)


POSES = [
    np.array([0.3, -0.5, 0.8, 0.4, -0.6, 1.1]),
    np.array([-1.0, 0.4, -0.9, 1.5, 0.7, -2.0]),
    np.array([2.0, 0.2, 0.3, -0.7, -1.2, 0.5]),
    np.array([0.0, 0.78, 0.5, 0.1, 0.9, 0.0]),
]


@pytest.mark.parametrize("q", POSES, ids=[f"pose{i}" for i in range(len(POSES))])
def test_ik_round_trip_all_eight_configurations(q: np.ndarray) -> None:
    T = ROBOT.fkine(q)
    sols = []
    for config in IK_CONFIGS:
        s = ikine_puma_config(MODEL, T, config)
        assert s is not None, config
        np.testing.assert_allclose(ROBOT.fkine(s), T, atol=1e-10, err_msg=config)
        sols.append(s)
    # Eight distinct joint solutions (modulo 2 pi) of the same pose.
    for i in range(8):
        for j in range(i + 1, 8):
            diff = np.mod(sols[i] - sols[j] + np.pi, 2 * np.pi) - np.pi
            assert np.max(np.abs(diff)) > 1e-6, (IK_CONFIGS[i], IK_CONFIGS[j])
    # The configuration we started from is one of them.
    assert any(np.allclose(np.mod(s - q + np.pi, 2 * np.pi) - np.pi, 0, atol=1e-9) for s in sols)


def test_wrist_flip_and_arm_letters_mean_what_they_say() -> None:
    T = ROBOT.fkine(POSES[0])
    for arm in "lr":
        for elbow in "ud":
            n = ikine_puma_config(MODEL, T, arm + elbow + "n")
            f = ikine_puma_config(MODEL, T, arm + elbow + "f")
            assert n is not None and f is not None
            # Same arm, opposite wrist: q5 changes sign, q4 and q6 turn by pi.
            np.testing.assert_allclose(f[4], -n[4], atol=1e-12)
            d4 = np.mod(f[3] - n[3], 2 * np.pi)
            assert d4 == pytest.approx(np.pi, abs=1e-9)
    # qz is a right-handed configuration (Paul's convention in the Toolbox).
    s = ikine_puma_config(MODEL, ROBOT.fkine(np.array([0.2, 0.3, 0.4, 0.3, -0.5, 0.2])), "run")
    np.testing.assert_allclose(s, [0.2, 0.3, 0.4, 0.3, -0.5, 0.2], atol=1e-9)


def test_ikine_returns_only_solutions_within_limits() -> None:
    for q in POSES:
        T = ROBOT.fkine(q)
        sols = ROBOT.ikine(T)
        assert sols, "a pose built from in-limit joints has an in-limit solution"
        for s in sols:
            assert MODEL.within_limits(s)
            np.testing.assert_allclose(ROBOT.fkine(s), T, atol=1e-10)
        expected = sum(
            1
            for c in IK_CONFIGS
            if (s := ikine_puma_config(MODEL, T, c)) is not None and MODEL.within_limits(s)
        )
        assert len(sols) == expected


def test_unreachable_pose_has_no_solution() -> None:
    T = np.eye(4)
    T[:3, 3] = (2.0, 0.0, 1.0)
    assert ROBOT.ikine(T) == []
    assert ikine_puma_config(MODEL, T, "lun") is None


def test_bad_inputs_name_the_element() -> None:
    with pytest.raises(RobotSimError, match="q_rad"):
        ROBOT.fkine([0.0, 1.0])
    with pytest.raises(RobotSimError, match="q_rad"):
        ROBOT.fkine([0.0, 1.0, np.nan, 0, 0, 0])
    with pytest.raises(RobotSimError, match="T_base_ee"):
        ROBOT.ikine(np.ones((4, 4)))
    with pytest.raises(RobotSimError, match="config"):
        ikine_puma_config(MODEL, ROBOT.fkine(ROBOT.qz), "lx")
    with pytest.raises(RobotSimError, match="exclusive"):
        ikine_puma_config(MODEL, ROBOT.fkine(ROBOT.qz), "lr")


@pytest.mark.parametrize("pose", ["qz", "qr", "qs"])
def test_ik_at_wrist_singular_named_poses(pose: str) -> None:
    # q5 = 0 aligns joints 4 and 6: only q4 + q6 is defined, IK must still
    # reproduce the pose exactly.
    T = ROBOT.fkine(MODEL.poses[pose])
    sols = ROBOT.ikine(T)
    assert sols
    for s in sols:
        np.testing.assert_allclose(ROBOT.fkine(s), T, atol=1e-10)


_joint = st.floats(min_value=-2.5, max_value=2.5, allow_nan=False)


@settings(derandomize=True, max_examples=60, deadline=None)
@given(st.tuples(_joint, _joint, _joint, _joint, _joint, _joint))
def test_property_every_configuration_round_trips(q_tuple: tuple[float, ...]) -> None:
    q = np.array(q_tuple)
    T = ROBOT.fkine(q)
    for config in IK_CONFIGS:
        s = ikine_puma_config(MODEL, T, config)
        assert s is not None, config  # a pose of the arm is reachable in all 8 ways
        np.testing.assert_allclose(ROBOT.fkine(s), T, atol=1e-8, err_msg=config)

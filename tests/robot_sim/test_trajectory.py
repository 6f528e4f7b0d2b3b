"""Quintic joint trajectories and Cartesian straight lines."""

from __future__ import annotations

import numpy as np
import pytest

from robot_sim import (
    JointQuintic,
    Puma560,
    RobotSimError,
    SampledTrajectory,
    cartesian_line,
    interpolate_pose,
    quintic_scaling,
)
from robot_sim.trajectory import _rot_exp, _rot_log

ROBOT = Puma560()


def test_quintic_boundary_conditions() -> None:
    s, ds, dds = quintic_scaling(np.array([0.0, 1.0]))
    np.testing.assert_allclose(s, [0, 1])
    np.testing.assert_allclose(ds, [0, 0])
    np.testing.assert_allclose(dds, [0, 0])
    # Symmetric about the midpoint, peak speed 15/8 there.
    s_mid, ds_mid, dds_mid = quintic_scaling(0.5)
    assert s_mid == pytest.approx(0.5)
    assert ds_mid == pytest.approx(15 / 8)
    assert dds_mid == pytest.approx(0.0, abs=1e-12)


def test_quintic_derivatives_match_finite_differences() -> None:
    traj = JointQuintic(ROBOT.qz, ROBOT.qr, 2.0)
    t = np.linspace(0.1, 1.9, 7)
    h = 1e-5
    _, qd, qdd = traj.evaluate(t)
    qp, qdp, _ = traj.evaluate(t + h)
    qm, qdm, _ = traj.evaluate(t - h)
    np.testing.assert_allclose(qd, (qp - qm) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(qdd, (qdp - qdm) / (2 * h), atol=1e-6)
    # Peak joint speed of a quintic is 15/8 * distance / T.
    _, qd_mid, _ = traj.evaluate(1.0)
    np.testing.assert_allclose(qd_mid, 15 / 8 * (ROBOT.qr - ROBOT.qz) / 2.0, atol=1e-12)


def test_quintic_samples_end_on_goal_with_marker() -> None:
    samples = list(JointQuintic(ROBOT.qz, ROBOT.qr, 0.5).samples(1e-3))
    assert len(samples) == 500
    assert [s.last for s in samples].count(True) == 1 and samples[-1].last
    np.testing.assert_allclose(samples[-1].q_rad, ROBOT.qr)
    np.testing.assert_allclose(samples[-1].qd_rad_s, 0.0, atol=1e-12)


def test_rotation_log_exp_round_trip() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        v = rng.normal(size=3)
        v *= rng.uniform(0, 3.1) / np.linalg.norm(v)
        np.testing.assert_allclose(_rot_log(_rot_exp(v)), v, atol=1e-9)
    v = np.array([0.0, 0.0, np.pi])
    np.testing.assert_allclose(_rot_exp(_rot_log(_rot_exp(v))), _rot_exp(v), atol=1e-9)


def test_cartesian_line_is_straight_and_reaches_goal() -> None:
    q0 = np.array([0.1, 0.5, -0.5, 0.2, 0.4, 0.1])
    T0 = ROBOT.fkine(q0)
    T1 = T0.copy()
    T1[:3, 3] += [-0.1, 0.1, -0.2]
    T1[:3, :3] = T1[:3, :3] @ _rot_exp(np.array([0.3, -0.2, 0.5]))
    q = cartesian_line(ROBOT.model, T0, T1, 0.2, 1e-3, q_start_rad=q0)
    assert q.shape == (201, 6)
    np.testing.assert_allclose(q[0], q0, atol=1e-9)
    np.testing.assert_allclose(ROBOT.fkine(q[-1]), T1, atol=1e-9)
    d = T1[:3, 3] - T0[:3, 3]
    axis = _rot_log(T0[:3, :3].T @ T1[:3, :3])
    for qk in q[::20]:
        T = ROBOT.fkine(qk)
        off = T[:3, 3] - T0[:3, 3]
        # On the segment: no component perpendicular to the direction.
        perp = off - (off @ d) / (d @ d) * d
        assert np.linalg.norm(perp) < 1e-9
        # Orientation on the geodesic: R0^T R is a rotation about the same axis.
        w = _rot_log(T0[:3, :3].T @ T[:3, :3])
        assert np.linalg.norm(np.cross(w, axis)) < 1e-9
    # Joint motion is continuous at 1 ms: no jump to another IK branch.
    assert np.max(np.abs(np.diff(q, axis=0))) < 0.05
    traj = SampledTrajectory(q, 1e-3)
    refs = list(traj.samples())
    assert len(refs) == 200 and refs[-1].last


def test_interpolate_pose_endpoints() -> None:
    T0 = ROBOT.fkine(ROBOT.qz)
    T1 = ROBOT.fkine(np.array([0.3, 0.2, 0.1, 0.5, 0.4, 0.3]))
    np.testing.assert_allclose(interpolate_pose(T0, T1, 0.0), T0, atol=1e-12)
    np.testing.assert_allclose(interpolate_pose(T0, T1, 1.0), T1, atol=1e-12)


def test_unreachable_line_names_the_sample() -> None:
    T0 = ROBOT.fkine(np.array([0.1, 0.5, -0.5, 0.2, 0.4, 0.1]))
    T1 = T0.copy()
    T1[:3, 3] += [1.0, 0.0, 0.5]
    with pytest.raises(RobotSimError, match="unreachable"):
        cartesian_line(ROBOT.model, T0, T1, 0.1, 1e-3)


def test_bad_trajectory_inputs() -> None:
    with pytest.raises(RobotSimError, match="duration_s"):
        JointQuintic(ROBOT.qz, ROBOT.qr, 0.0)
    with pytest.raises(RobotSimError, match="q1_rad"):
        JointQuintic(ROBOT.qz, [0.0, 1.0], 1.0)
    with pytest.raises(RobotSimError, match="dt_s"):
        list(JointQuintic(ROBOT.qz, ROBOT.qr, 1.0).samples(-1.0))

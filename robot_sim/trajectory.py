"""Trajectory generation: joint-space quintics and Cartesian straight lines.

This is the RSI side of the paper's Fig. 3 (section IV.A): "the trajectory
is calculated by the RSI and the ring buffer is filled with the trajectory
sampled points". Trajectories are sampled lazily at the controller period so
that a producer can top up a bounded ring buffer without materialising the
whole motion.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from robot_sim.errors import RobotSimError
from robot_sim.kinematics import IK_CONFIGS, ikine_puma, ikine_puma_config
from robot_sim.model import SerialModel


@dataclass(frozen=True)
class Reference:
    """One sampled joint reference for the controllers.

    Attributes:
        q_rad: Position reference (n,).
        qd_rad_s: Velocity reference (n,).
        qdd_rad_s2: Acceleration reference (n,).
        last: True on the final sample of a trajectory (end-of-motion marker:
            an empty buffer after it is idle, not an underrun).
    """

    q_rad: np.ndarray
    qd_rad_s: np.ndarray
    qdd_rad_s2: np.ndarray
    last: bool = False


def quintic_scaling(tau: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintic time scaling s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 on [0, 1].

    The unique fifth-order polynomial with s(0) = 0, s(1) = 1 and zero first
    and second derivatives at both ends (Lynch and Park, *Modern Robotics*,
    2017, section 9.2.2.1).

    Args:
        tau: Normalised time, clipped to [0, 1].

    Returns:
        (s, ds/dtau, d2s/dtau2).

    Example:
        >>> [float(x) for x in quintic_scaling(0.5)]
        [0.5, 1.875, 0.0]
    """
    t = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    t2 = t * t
    t3 = t2 * t
    s = t3 * (10.0 - 15.0 * t + 6.0 * t2)
    ds = 30.0 * t2 * (1.0 - 2.0 * t + t2)
    dds = 60.0 * t * (1.0 - 3.0 * t + 2.0 * t2)
    return s, ds, dds


def _n_samples(duration_s: float, dt_s: float) -> int:
    if not (duration_s > 0 and math.isfinite(duration_s)):
        raise RobotSimError("duration_s", f"must be a positive finite time, got {duration_s!r}")
    if not (dt_s > 0 and math.isfinite(dt_s)):
        raise RobotSimError("dt_s", f"must be a positive finite period, got {dt_s!r}")
    return max(1, round(duration_s / dt_s))


class JointQuintic:
    """Joint-space quintic from q0 to q1 with zero boundary velocity and acceleration.

    ``q(t) = q0 + (q1 - q0) s(t / T)`` with :func:`quintic_scaling`.

    Args:
        q0_rad: Start configuration (n,).
        q1_rad: Goal configuration (n,).
        duration_s: Motion time T.
    """

    def __init__(self, q0_rad: Any, q1_rad: Any, duration_s: float) -> None:
        self.q0 = np.array(q0_rad, dtype=float)
        self.q1 = np.array(q1_rad, dtype=float)
        if self.q0.shape != self.q1.shape or self.q0.ndim != 1:
            raise RobotSimError("q1_rad", "start and goal must be vectors of the same length")
        if not (np.all(np.isfinite(self.q0)) and np.all(np.isfinite(self.q1))):
            raise RobotSimError("q1_rad", "contains a non-finite value")
        if not (duration_s > 0 and math.isfinite(duration_s)):
            raise RobotSimError("duration_s", f"must be a positive finite time, got {duration_s!r}")
        self.duration_s = float(duration_s)

    def evaluate(self, t_s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration at times t (scalar or (m,)).

        Returns:
            Arrays of shape (n,) for scalar t, else (m, n).
        """
        T = self.duration_s
        s, ds, dds = quintic_scaling(np.asarray(t_s, dtype=float) / T)
        dq = self.q1 - self.q0
        s, ds, dds = (np.asarray(x)[..., None] for x in (s, ds, dds))
        return self.q0 + dq * s, dq * ds / T, dq * dds / (T * T)

    def samples(self, dt_s: float) -> Iterator[Reference]:
        """References at t = dt, 2 dt, ..., T (the first period moves off q0)."""
        m = _n_samples(self.duration_s, dt_s)
        block = 256  # evaluated in vectorised blocks: one numpy pass per 256 samples
        for start in range(1, m + 1, block):
            ks = np.arange(start, min(start + block, m + 1))
            q, qd, qdd = self.evaluate(np.minimum(ks * dt_s, self.duration_s))
            for i, k in enumerate(ks):
                yield Reference(q[i], qd[i], qdd[i], last=bool(k == m))


def _rot_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector (axis * angle) of a rotation matrix (Rodrigues inverse)."""
    cos_th = float(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))
    th = math.acos(cos_th)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if th < 1e-9:
        return 0.5 * w
    if math.pi - th < 1e-6:
        # Near pi the antisymmetric part vanishes; use the symmetric part.
        B = 0.5 * (R + np.eye(3))
        axis = np.sqrt(np.clip(np.diag(B), 0.0, None))
        k = int(np.argmax(axis))
        axis = B[k] / axis[k]
        return th * axis / np.linalg.norm(axis)
    return th / (2.0 * math.sin(th)) * w


def _rot_exp(v: np.ndarray) -> np.ndarray:
    """Rotation matrix of a rotation vector (Rodrigues' formula)."""
    th = float(np.linalg.norm(v))
    if th < 1e-12:
        return np.eye(3)
    k = v / th
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(th) * K + (1.0 - math.cos(th)) * (K @ K)


def interpolate_pose(T0: np.ndarray, T1: np.ndarray, s: float) -> np.ndarray:
    """Pose on the straight line from T0 to T1 at fraction s.

    Position is linear; orientation follows the geodesic
    ``R(s) = R0 exp(s log(R0^T R1))`` (constant angular velocity axis,
    equivalent to quaternion slerp).
    """
    T = np.eye(4)
    T[:3, 3] = (1.0 - s) * T0[:3, 3] + s * T1[:3, 3]
    T[:3, :3] = T0[:3, :3] @ _rot_exp(s * _rot_log(T0[:3, :3].T @ T1[:3, :3]))
    return T


def cartesian_line(
    model: SerialModel,
    T0_base_ee: Any,
    T1_base_ee: Any,
    duration_s: float,
    dt_s: float,
    q_start_rad: Any | None = None,
    config: str | None = None,
) -> np.ndarray:
    """Joint samples of a Cartesian straight line with quintic timing, via analytic IK.

    Each sample time t = k dt (k = 0..m) maps to s(t / T) and the pose
    :func:`interpolate_pose`. The joint solution is the one of ``config``
    when given; otherwise the arm keeps the configuration (arm, elbow,
    wrist) it starts in at ``q_start_rad``, falling back to the in-limit IK
    solution nearest to the previous sample when that branch leaves the
    limits or jumps (near a singularity). Angles are unwrapped to stay
    continuous across +-pi.

    Args:
        model: A Puma-like model.
        T0_base_ee: Start pose (4, 4).
        T1_base_ee: End pose (4, 4).
        duration_s: Motion time.
        dt_s: Sampling period.
        q_start_rad: Configuration the motion starts from (selects the branch).
        config: Fixed IK configuration string instead of nearest-branch tracking.

    Returns:
        (m + 1, n) joint positions at t = 0, dt, ..., T.

    Raises:
        RobotSimError: A sample pose is unreachable within the joint limits.
    """
    T0 = np.asarray(T0_base_ee, dtype=float)
    T1 = np.asarray(T1_base_ee, dtype=float)
    m = _n_samples(duration_s, dt_s)
    s_all, _, _ = quintic_scaling(np.arange(m + 1) / m)
    prev = None if q_start_rad is None else model.check_q(q_start_rad, "q_start_rad")
    track = config
    if track is None and prev is not None:
        # Follow the configuration the arm starts in; one IK per sample
        # instead of eight, with a nearest-solution fallback near singularities.
        track = _config_of(model, T0, prev)
    out = np.empty((m + 1, model.n))
    for k, s in enumerate(s_all):
        T = interpolate_pose(T0, T1, float(s))
        q = None
        if track is not None:
            q = _continuous(ikine_puma_config(model, T, track), prev)
            if q is not None and not model.within_limits(q):
                q = None
            if config is None and q is not None and prev is not None and _jump(q, prev) > 0.2:
                q = None  # branch switch near a singularity: use the nearest instead
        if q is None and config is None:
            cands = [_continuous(c, prev) for c in ikine_puma(model, T)]
            cands = [c for c in cands if c is not None and model.within_limits(c)]
            if cands:
                q = cands[0] if prev is None else min(cands, key=lambda c: _jump(c, prev))
        if q is None:
            raise RobotSimError(
                "T_base_ee", f"Cartesian line sample {k} (t = {k * dt_s:.3f} s) is unreachable"
            )
        out[k] = q
        prev = q
    return out


def _continuous(q: np.ndarray | None, prev: np.ndarray | None) -> np.ndarray | None:
    # The representative of q (mod 2 pi per joint) nearest to prev.
    if q is None or prev is None:
        return q
    return prev + np.pi - np.mod(np.pi - (q - prev), 2 * np.pi)


def _jump(q: np.ndarray, prev: np.ndarray) -> float:
    return float(np.max(np.abs(q - prev)))


def _config_of(model: SerialModel, T: np.ndarray, q: np.ndarray) -> str | None:
    """The configuration string whose IK solution at T is q (mod 2 pi), if any."""
    for c in IK_CONFIGS:
        s = _continuous(ikine_puma_config(model, T, c), q)
        if s is not None and _jump(s, q) < 1e-6:
            return c
    return None


class SampledTrajectory:
    """A trajectory given as joint samples at a fixed period.

    Velocities and accelerations are finite differences (central inside,
    one-sided at the ends) of the samples.

    Args:
        q_samples_rad: (m + 1, n) joint positions at t = 0, dt, ..., m dt.
        dt_s: Sampling period.
    """

    def __init__(self, q_samples_rad: Any, dt_s: float) -> None:
        q = np.asarray(q_samples_rad, dtype=float)
        if q.ndim != 2 or q.shape[0] < 2:
            raise RobotSimError("q_samples_rad", "need at least two samples of shape (m+1, n)")
        if not (dt_s > 0 and math.isfinite(dt_s)):
            raise RobotSimError("dt_s", f"must be a positive finite period, got {dt_s!r}")
        self.q = q
        self.dt_s = float(dt_s)
        self.qd = np.gradient(q, dt_s, axis=0)
        self.qdd = np.gradient(self.qd, dt_s, axis=0)

    @property
    def duration_s(self) -> float:
        """Total time m dt."""
        return (self.q.shape[0] - 1) * self.dt_s

    def samples(self, dt_s: float | None = None) -> Iterator[Reference]:
        """References at t = dt, ..., T (sample 0 is the start configuration)."""
        if dt_s is not None and abs(dt_s - self.dt_s) > 1e-12:
            raise RobotSimError("dt_s", f"trajectory was sampled at {self.dt_s} s, not {dt_s} s")
        m = self.q.shape[0] - 1
        for k in range(1, m + 1):
            yield Reference(self.q[k], self.qd[k], self.qdd[k], last=(k == m))

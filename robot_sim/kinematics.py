"""Forward kinematics, geometric Jacobian and the Puma's analytic IK.

Standard Denavit-Hartenberg link transform (Corke 2017, eq. 7.4):
``A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``; the base-to-link-i frame
is ``T_0^i = A_1 ... A_i``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from robot_sim.errors import RobotSimError
from robot_sim.model import SerialModel


def link_transforms(model: SerialModel, q_rad: np.ndarray) -> np.ndarray:
    """The n DH link transforms A_i(q_i), built in one vectorised pass.

    Args:
        model: The arm.
        q_rad: Joint angles (n,).

    Returns:
        (n, 4, 4) array, A[i] = transform from frame i-1 to frame i.
    """
    ct = np.cos(q_rad)
    st = np.sin(q_rad)
    ca = np.cos(model.alpha_rad)
    sa = np.sin(model.alpha_rad)
    A = np.zeros((model.n, 4, 4))
    A[:, 0, 0] = ct
    A[:, 0, 1] = -st * ca
    A[:, 0, 2] = st * sa
    A[:, 0, 3] = model.a_m * ct
    A[:, 1, 0] = st
    A[:, 1, 1] = ct * ca
    A[:, 1, 2] = -ct * sa
    A[:, 1, 3] = model.a_m * st
    A[:, 2, 1] = sa
    A[:, 2, 2] = ca
    A[:, 2, 3] = model.d_m
    A[:, 3, 3] = 1.0
    return A


def link_frames(model: SerialModel, q_rad: Any) -> np.ndarray:
    """Base-frame poses of every link frame, T_base_link.

    The chain product exploits the DH structure of A_i so that each link
    costs ~40 scalar operations; on 6 joints this beats six numpy 4x4
    products by a wide margin, which matters at 1 kHz.

    Args:
        model: The arm.
        q_rad: Joint angles (n,).

    Returns:
        (n + 1, 4, 4) array; index 0 is the base (identity), index i the frame
        attached to the end of link i.
    """
    n = model.n
    out = np.zeros((n + 1, 4, 4))
    out[:, 3, 3] = 1.0
    out[:, :3, :] = _frames34(model, model.check_q(q_rad))
    return out


def _frames34(model: SerialModel, q: np.ndarray) -> np.ndarray:
    # Unchecked core of link_frames for the simulator's inner loop: the top
    # three rows [R | p] of every T_base_link, shape (n + 1, 3, 4).
    n = model.n
    # Rows of R (x, y, z columns kept as tuples) and origin p of frame i-1.
    x0, x1, x2 = 1.0, 0.0, 0.0
    y0, y1, y2 = 0.0, 1.0, 0.0
    z0, z1, z2 = 0.0, 0.0, 1.0
    p0, p1, p2 = 0.0, 0.0, 0.0
    rows = [(x0, y0, z0, p0, x1, y1, z1, p1, x2, y2, z2, p2)]
    for qi, (ca, sa, a, d) in zip(q.tolist(), _dh_consts(model), strict=True):
        c = math.cos(qi)
        s = math.sin(qi)
        # New axes: x' = c x + s y; y' = ca(-s x + c y) + sa z; z' = sa(s x - c y) + ca z
        u0, u1, u2 = c * x0 + s * y0, c * x1 + s * y1, c * x2 + s * y2
        v0, v1, v2 = -s * x0 + c * y0, -s * x1 + c * y1, -s * x2 + c * y2
        p0, p1, p2 = p0 + d * z0 + a * u0, p1 + d * z1 + a * u1, p2 + d * z2 + a * u2
        y0, y1, y2 = ca * v0 + sa * z0, ca * v1 + sa * z1, ca * v2 + sa * z2
        z0, z1, z2 = -sa * v0 + ca * z0, -sa * v1 + ca * z1, -sa * v2 + ca * z2
        x0, x1, x2 = u0, u1, u2
        rows.append((x0, y0, z0, p0, x1, y1, z1, p1, x2, y2, z2, p2))
    return np.array(rows).reshape(n + 1, 3, 4)


def _dh_consts(model: SerialModel) -> tuple[tuple[float, float, float, float], ...]:
    return model.derived("dh_consts", _make_dh_consts)


def _make_dh_consts(model: SerialModel) -> tuple[tuple[float, float, float, float], ...]:
    return tuple(
        (math.cos(al), math.sin(al), float(a), float(d))
        for al, a, d in zip(model.alpha_rad, model.a_m, model.d_m, strict=True)
    )


def fkine(model: SerialModel, q_rad: Any) -> np.ndarray:
    """Forward kinematics T_base_ee: base to the end of the last link (4, 4), metres."""
    return link_frames(model, q_rad)[-1]


def jacob0(model: SerialModel, q_rad: Any) -> np.ndarray:
    """Geometric Jacobian of the end frame, expressed in the base frame.

    Column i for a revolute joint is ``[z_{i-1} x (p_n - p_{i-1}); z_{i-1}]``
    (Siciliano et al., *Robotics: Modelling, Planning and Control*, 2009,
    eq. 3.30), so that ``[v; omega] = J(q) qd``.

    Args:
        model: The arm.
        q_rad: Joint angles (n,).

    Returns:
        (6, n) array, rows [vx, vy, vz, wx, wy, wz].
    """
    T = link_frames(model, q_rad)
    z = T[:-1, :3, 2]
    p = T[:-1, :3, 3]
    p_e = T[-1, :3, 3]
    J = np.empty((6, model.n))
    J[:3] = np.cross(z, p_e - p).T
    J[3:] = z.T
    return J


def _check_T(T_base_ee: Any) -> np.ndarray:
    T = np.asarray(T_base_ee, dtype=float)
    if T.shape != (4, 4):
        raise RobotSimError("T_base_ee", f"expected a (4, 4) homogeneous transform, got {T.shape}")
    if not np.all(np.isfinite(T)):
        raise RobotSimError("T_base_ee", "contains a non-finite value")
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise RobotSimError("T_base_ee", "rotation part is not a proper rotation matrix")
    return T


def _wrap(angle: np.ndarray | float) -> np.ndarray:
    # Into (-pi, pi]: joint limits of the Puma are quoted about zero.
    return np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), 2 * np.pi)


IK_CONFIGS = ("lun", "luf", "ldn", "ldf", "run", "ruf", "rdn", "rdf")
"""The eight arm/elbow/wrist configuration strings of the Puma."""


def _validate_config(config: str) -> tuple[bool, bool, bool]:
    allowed = set("lrudnf")
    bad = [c for c in config if c not in allowed]
    if bad:
        raise RobotSimError("config", f"unknown letter {bad[0]!r}; use l/r, u/d, n/f")
    for a, b in ("lr", "ud", "nf"):
        if a in config and b in config:
            raise RobotSimError("config", f"letters {a!r} and {b!r} are exclusive")
    return "r" in config, "d" in config, "f" in config


def ikine_puma_config(model: SerialModel, T_base_ee: Any, config: str = "lun") -> np.ndarray | None:
    """Analytic inverse kinematics of the Puma 560 for one configuration.

    Closed form of Paul and Zhang, "Computationally efficient kinematics for
    manipulators with spherical wrists based on the homogeneous
    transformation representation", IJRR 5(2), 1986, pp. 32-44, as in the
    Toolbox's ``Puma560.ikine_a``. The wrist centre equals the tool point
    because d5 = d6 = a6 = 0. With ``V = px c1 + py s1`` and ``pz`` measured
    from the shoulder, the arm equations are

    * ``-px s1 + py c1 = -d3`` (shoulder offset) gives q1 (left/right),
    * ``V c2 + pz s2 = (V^2 + pz^2 + a2^2 - a3^2 - d4^2) / (2 a2)`` gives q2
      (elbow up/down),
    * ``a3 c3 - d4 s3 = V c2 + pz s2 - a2`` and
      ``a3 s3 + d4 c3 = pz c2 - V s2`` give q3,

    and the wrist, ``R_3^6 = Rz(q4) Ry(-q5) Rz(q6)`` (a ZYZ Euler set),
    gives q4..q6 (no-flip: the Euler middle angle in [0, pi], i.e. q5 <= 0).

    Args:
        model: A Puma-like model (a1 = 0, alpha = [pi/2, 0, -pi/2, pi/2, -pi/2, 0]).
        T_base_ee: Desired end pose (4, 4).
        config: Letters selecting the solution: "l"/"r" arm (left/right,
            default l), "u"/"d" elbow (up/down, default u), "n"/"f" wrist
            (no-flip/flip, default n).

    Returns:
        Joint angles (6,) wrapped into (-pi, pi], or None when the position
        is out of reach. Joint limits are not checked here.

    Raises:
        RobotSimError: Bad transform or configuration string.
    """
    T = _check_T(T_base_ee)
    right, down, flip = _validate_config(config)
    a2, a3 = model.a_m[1], model.a_m[2]
    d1, d3, d4 = model.d_m[0], model.d_m[2], model.d_m[3]
    px, py, pz = T[0, 3], T[1, 3], T[2, 3] - d1

    r = math.hypot(px, py)
    if r < abs(d3) or r == 0.0:
        return None
    phi = math.atan2(py, px)
    off = math.asin(d3 / r)
    q1 = phi + off if right else phi + math.pi - off

    c1, s1 = math.cos(q1), math.sin(q1)
    V = px * c1 + py * s1
    rho = math.hypot(V, pz)
    if rho == 0.0:
        return None
    K = (V * V + pz * pz + a2 * a2 - a3 * a3 - d4 * d4) / (2.0 * a2 * rho)
    if abs(K) > 1.0:
        return None
    n2 = -1.0 if down else 1.0
    if right:
        n2 = -n2  # Paul and Zhang's elbow sign flips with the arm side
    q2 = math.atan2(pz, V) + n2 * math.acos(K)
    c2, s2 = math.cos(q2), math.sin(q2)
    X = V * c2 + pz * s2 - a2
    Y = pz * c2 - V * s2
    q3 = math.atan2(Y, X) - math.atan2(d4, a3)

    q = np.array([q1, q2, q3, 0.0, 0.0, 0.0])
    A = link_transforms(model, q)
    R03 = (A[0] @ A[1] @ A[2])[:3, :3]
    R = R03.T @ T[:3, :3]
    sb = math.hypot(R[0, 2], R[1, 2])
    if sb < 1e-12:
        # Wrist singularity (q5 = 0): only q4 + q6 is defined; put it all in q6.
        q4 = 0.0
        q5 = 0.0
        q6 = math.atan2(R[1, 0], R[0, 0])
    else:
        if flip:
            q4 = math.atan2(-R[1, 2], -R[0, 2])
            q6 = math.atan2(-R[2, 1], R[2, 0])
            beta = -math.atan2(sb, R[2, 2])
        else:
            q4 = math.atan2(R[1, 2], R[0, 2])
            q6 = math.atan2(R[2, 1], -R[2, 0])
            beta = math.atan2(sb, R[2, 2])
        q5 = -beta  # R_3^6 = Rz(q4) Ry(-q5) Rz(q6)
    q[3:] = (q4, q5, q6)
    return _wrap(q)


def ikine_puma(model: SerialModel, T_base_ee: Any) -> list[np.ndarray]:
    """All analytic IK solutions of the Puma that lie within the joint limits.

    Tries the eight arm/elbow/wrist configurations of
    :func:`ikine_puma_config` (angles wrapped into (-pi, pi]; the +-2 pi
    aliases of joints 4 and 6 allowed by their +-266 deg range are not
    enumerated) and keeps the distinct ones inside ``model.qlim_rad``.

    Args:
        model: A Puma-like model.
        T_base_ee: Desired end pose (4, 4).

    Returns:
        List of (6,) joint vectors, possibly empty when out of reach.
    """
    out: list[np.ndarray] = []
    for config in IK_CONFIGS:
        q = ikine_puma_config(model, T_base_ee, config)
        if q is None or not model.within_limits(q):
            continue
        if any(np.allclose(_wrap(q - s), 0.0, atol=1e-9) for s in out):
            continue
        out.append(q)
    return out

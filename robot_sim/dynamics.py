"""Rigid-body dynamics of a serial arm with motor armature and friction.

The inverse dynamics is the recursive Newton-Euler algorithm (Luh, Walker
and Paul, "On-line computational scheme for mechanical manipulators",
ASME J. Dyn. Sys. Meas. Control 102, 1980), written in the base frame so
that every recursion is a cumulative sum over links and the whole algorithm
is vectorised over links *and* over a batch of (qd, qdd, gravity) triples:

* outward: ``w_i = sum_{j<=i} z_{j-1} qd_j``,
  ``wd_i = sum_{j<=i} (z_{j-1} qdd_j + w_{j-1} x z_{j-1} qd_j)``,
  ``a_i = -g + sum_{j<=i} (wd_j x D_j + w_j x (w_j x D_j))`` with
  ``D_j = o_j - o_{j-1}`` (gravity enters as a base acceleration),
  centre-of-mass acceleration ``ac_i = a_i + wd_i x r_i + w_i x (w_i x r_i)``;
* Newton-Euler per link: ``F_i = m_i ac_i``,
  ``N_i = I_i wd_i + w_i x (I_i w_i)`` with ``I_i = R_i Ic_i R_i^T``;
* inward: the joint-i moment about ``o_{i-1}`` on the sub-chain i..n,
  ``n_i = sum_{k>=i} (N_k + c_k x F_k) - o_{i-1} x sum_{k>=i} F_k``, and
  ``tau_i = z_{i-1} . n_i``.

Motor effects follow the Robotics Toolbox ``DHRobot.rne`` exactly:
``tau_i += G_i^2 Jm_i qdd_i - friction_i(qd_i)`` where the Toolbox friction
(``Link.friction``) is ``-|G| (B |G| qd + Tc(sign qd))``, i.e. the motor must
supply ``|G| B |G| qd + |G| Tc+`` for qd > 0 and ``... + |G| Tc-`` for qd < 0
(Corke 2017, section 9.1.4). :func:`friction` returns that supplied torque.

The simulator's inner loop uses :func:`dynamics_terms` instead: M(q),
C(q, qd) qd and g(q) from the centre-of-mass Jacobians (projection of the
same Newton-Euler equations), sharing one set of frames; forward dynamics
solves ``M(q) qdd = tau - C(q, qd) qd - g(q) - friction(qd)`` (Cholesky, no
inverse). The tests check the two formulations against each other and
against an independent link-frame recursion.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.linalg.lapack import dposv as _dposv

from robot_sim.errors import RobotSimError
from robot_sim.kinematics import _frames34, link_frames
from robot_sim.model import SerialModel

_EPS = np.zeros((3, 3, 3))
_EPS[0, 1, 2] = _EPS[1, 2, 0] = _EPS[2, 0, 1] = 1.0
_EPS[0, 2, 1] = _EPS[2, 1, 0] = _EPS[1, 0, 2] = -1.0


# _SKEW[j, 3 i + k] = eps_ijk, so (a @ _SKEW).reshape(3, 3) is the skew matrix of a.
_SKEW = _EPS.transpose(1, 0, 2).reshape(3, 9).copy()


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # (a x b)_i = eps_ijk a_j b_k; one einsum beats np.cross's ~20 us of
    # argument handling on these tiny arrays.
    return np.einsum("ijk,...j,...k->...i", _EPS, a, b)


def rne_rigid_batch(
    model: SerialModel,
    frames: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    gravity: np.ndarray,
) -> np.ndarray:
    """Rigid-body Newton-Euler torques for a batch, without motors or friction.

    Args:
        model: The arm.
        frames: ``link_frames(model, q)`` (n + 1, 4, 4).
        qd: Joint velocities (k, n).
        qdd: Joint accelerations (k, n).
        gravity: Gravity vector per batch row (k, 3), base frame.

    Returns:
        (k, n) joint torques.
    """
    R = frames[:, :3, :3]
    o = frames[:, :3, 3]
    z = R[:-1, :, 2]  # joint i turns about z_{i-1}
    o_prev = o[:-1]
    R_i = R[1:]
    rc = (R_i @ model.r_com_m[:, :, None])[..., 0]  # o_i -> c_i in the base frame
    c = o[1:] + rc
    I0 = R_i @ model.inertia_com_kgm2 @ R_i.transpose(0, 2, 1)
    # D_i = o_i - o_{i-1} and r_i share the same rigid-body acceleration formula.
    P = np.stack((o[1:] - o_prev, rc))[:, None]  # (2, 1, n, 3)

    wz = qd[:, :, None] * z
    w = np.cumsum(wz, axis=1)
    wd = np.cumsum(qdd[:, :, None] * z + _cross(w - wz, wz), axis=1)
    w2 = w[None]
    acc = _cross(wd[None], P) + _cross(w2, _cross(w2, P))  # (2, k, n, 3)
    a = np.cumsum(acc[0], axis=1) - gravity[:, None, :]
    F = model.mass_kg[None, :, None] * (a + acc[1])
    Iw = I0 @ np.stack((wd, w), axis=-1)  # (k, n, 3, 2): I wd and I w
    N = Iw[..., 0] + _cross(w, Iw[..., 1])

    FN = np.concatenate((F, N + _cross(c, F)), axis=-1)[:, ::-1].cumsum(axis=1)[:, ::-1]
    n_i = FN[..., 3:] - _cross(o_prev, FN[..., :3])
    return (n_i * z).sum(axis=-1)


def friction(model: SerialModel, qd_rad_s: Any, smoothing_rad_s: float | None = None) -> np.ndarray:
    """Joint friction torque that the motors must supply (Toolbox convention).

    ``f_i = |G_i| (B_i |G_i| qd_i + Tc_i(qd_i))`` with ``Tc = Tc+`` for
    qd > 0, ``Tc-`` (negative) for qd < 0 and 0 at rest, exactly the negative
    of the Toolbox ``Link.friction`` (Corke 2017, eq. 9.4).

    Args:
        model: The arm.
        qd_rad_s: Joint velocities (n,).
        smoothing_rad_s: None for the Toolbox's discontinuous sign. A positive
            velocity v_s replaces sign(qd) by tanh(qd / v_s) (each side
            scaled by its own Tc) so that a fixed-step integrator does not
            chatter about qd = 0; see :mod:`robot_sim.plant`.

    Returns:
        (n,) friction torques in N.m.
    """
    qd = np.asarray(qd_rad_s, dtype=float)
    absG = np.abs(model.G)
    viscous = absG * model.B_Nms * absG * qd
    if smoothing_rad_s is None:
        s_pos = (qd > 0).astype(float)
        s_neg = -(qd < 0).astype(float)
    else:
        if smoothing_rad_s <= 0:
            raise RobotSimError("smoothing_rad_s", "must be positive or None")
        s = np.tanh(qd / smoothing_rad_s)
        s_pos = np.maximum(s, 0.0)
        s_neg = np.minimum(s, 0.0)
    # Tc_neg is negative, so -Tc_neg * s_neg tends to Tc_neg as s -> -1.
    coulomb = absG * (model.Tc_pos_Nm * s_pos - model.Tc_neg_Nm * s_neg)
    return viscous + coulomb


def friction_slope(model: SerialModel, qd_rad_s: np.ndarray, smoothing_rad_s: float) -> np.ndarray:
    """Derivative d friction / d qd of the smoothed model (n,), for implicit steps.

    ``|G|^2 B + |G| Tc (1 - tanh^2(qd / v_s)) / v_s`` with Tc of the side of qd.
    """
    absG = np.abs(model.G)
    qd = np.asarray(qd_rad_s, dtype=float)
    tc = np.where(qd >= 0, model.Tc_pos_Nm, -model.Tc_neg_Nm)
    sech2 = 1.0 - np.tanh(qd / smoothing_rad_s) ** 2
    return absG * model.B_Nms * absG + absG * tc * sech2 / smoothing_rad_s


def _smoothed_friction_and_slope(
    model: SerialModel, qd: np.ndarray, v_s: float
) -> tuple[np.ndarray, np.ndarray]:
    # friction() and friction_slope() in one pass sharing tanh (inner loop).
    visc, tc_pos, tc_neg = _friction_consts(model)
    th = np.tanh(qd / v_s)
    tc = np.where(th >= 0, tc_pos, tc_neg)
    return visc * qd + tc * th, visc + tc * (1.0 - th * th) / v_s


def _friction_consts(model: SerialModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # |G| B |G|, |G| Tc+ and -|G| Tc- of the immutable model, computed once.
    return model.derived("friction_consts", _make_friction_consts)


def _make_friction_consts(model: SerialModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    absG = np.abs(model.G)
    return absG * model.B_Nms * absG, absG * model.Tc_pos_Nm, -absG * model.Tc_neg_Nm


def _gravity_rows(model: SerialModel, k: int, with_gravity: bool) -> np.ndarray:
    g = np.zeros((k, 3))
    if with_gravity:
        g[:] = model.gravity_m_s2
    return g


def rne(
    model: SerialModel,
    q_rad: Any,
    qd_rad_s: Any,
    qdd_rad_s2: Any,
    *,
    gravity: bool = True,
    motor: bool = True,
    coulomb_smoothing_rad_s: float | None = None,
    with_friction: bool = True,
) -> np.ndarray:
    """Inverse dynamics: joint torques for a motion, as the Toolbox's ``rne``.

    ``tau = M_rigid(q) qdd + C(q, qd) qd + g(q) + G^2 Jm qdd + friction(qd)``.

    Args:
        model: The arm.
        q_rad: Joint angles (n,).
        qd_rad_s: Joint velocities (n,).
        qdd_rad_s2: Joint accelerations (n,).
        gravity: Include the model's gravity (0, 0, -9.81) m/s^2.
        motor: Include the armature term G^2 Jm qdd.
        coulomb_smoothing_rad_s: See :func:`friction`.
        with_friction: Include viscous and Coulomb friction.

    Returns:
        (n,) joint torques in N.m.
    """
    q = model.check_q(q_rad)
    qd = model.check_q(qd_rad_s, "qd_rad_s")
    qdd = model.check_q(qdd_rad_s2, "qdd_rad_s2")
    frames = link_frames(model, q)
    tau = rne_rigid_batch(model, frames, qd[None], qdd[None], _gravity_rows(model, 1, gravity))[0]
    if motor:
        tau = tau + model.armature_kgm2 * qdd
    if with_friction:
        tau = tau + friction(model, qd, coulomb_smoothing_rad_s)
    return tau


@dataclass(frozen=True)
class DynamicsTerms:
    """The terms of ``M(q) qdd + c(q, qd) + g(q) + f(qd) = tau`` at one state.

    Attributes:
        M: Joint-space inertia with armature G^2 Jm on the diagonal (n, n).
        c: Velocity-product (Coriolis and centripetal) torques C(q, qd) qd (n,).
        g: Gravity load (n,).
    """

    M: np.ndarray
    c: np.ndarray
    g: np.ndarray


def _consts(model: SerialModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return model.derived("dynamics_consts", _make_consts)


def _make_consts(model: SerialModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = model.n
    mask = np.tril(np.ones((n, n)))[:, :, None]  # link i depends on joints j <= i
    # I = L L^T per link from the eigen-decomposition (zero-safe, unlike Cholesky).
    evals, evecs = np.linalg.eigh(model.inertia_com_kgm2)
    sqrtI = evecs * np.sqrt(np.clip(evals, 0.0, None))[:, None, :]
    return mask, sqrtI, np.sqrt(model.mass_kg)


def dynamics_terms(
    model: SerialModel,
    q: np.ndarray,
    qd: np.ndarray,
    *,
    gravity: bool = True,
    frames: np.ndarray | None = None,
) -> DynamicsTerms:
    """M(q), C(q, qd) qd and g(q) by Jacobian projection (no RNE backward pass).

    With the centre-of-mass Jacobians ``Jv_i[:, j] = z_{j-1} x (c_i - o_{j-1})``
    and ``Jw_i[:, j] = z_{j-1}`` (j <= i), the equations of motion are the
    projection of each link's Newton-Euler equations (Kane's method;
    Siciliano et al. 2009, section 7.2):

    * ``M = sum_i m_i Jv_i^T Jv_i + Jw_i^T I_i Jw_i + diag(G^2 Jm)``,
    * ``g = -sum_i m_i Jv_i^T g_vec``,
    * ``c = sum_i Jv_i^T m_i a_i + Jw_i^T (I_i wd_i + w_i x I_i w_i)``, where
      ``a_i``, ``wd_i`` are the RNE outward-pass accelerations at qdd = 0.

    This shares one set of frames and Jacobians across all three terms,
    which is what makes the 1 kHz loop affordable in numpy.

    Args:
        model: The arm.
        q: Joint angles (n,) (not re-validated: the simulator's inner loop).
        qd: Joint velocities (n,).
        gravity: Include gravity.
        frames: Precomputed ``link_frames(model, q)`` (only the top three
            rows are read).

    Returns:
        The :class:`DynamicsTerms`.
    """
    mask, sqrtI, sqrt_m = _consts(model)
    n = model.n
    T = _frames34(model, q) if frames is None else np.asarray(frames)[:, :3, :]
    R = T[:, :, :3]
    o = T[:, :, 3]
    z = R[:-1, :, 2]
    o_prev = o[:-1]
    R_i = R[1:]
    rc = (R_i @ model.r_com_m[:, :, None])[..., 0]
    c_pos = o[1:] + rc

    # Cross products as skew-matrix products: S(a) = (a @ _SKEW).reshape(3, 3)
    # is one matmul, and S(a) @ B then handles many right operands at once.
    Sz = (z @ _SKEW).reshape(n, 3, 3)
    Jv = (Sz @ (c_pos[:, None, :] - o_prev[None, :, :])[..., None])[..., 0] * mask  # (i, j, 3)
    Jw = z[None, :, :] * mask
    L = R_i @ sqrtI  # I0_i = L_i L_i^T
    A = np.concatenate((Jv * sqrt_m[:, None, None], Jw @ L), axis=-1).transpose(1, 0, 2)
    A = A.reshape(n, -1)
    M = A @ A.T
    M.flat[:: n + 1] += model.armature_kgm2

    g = -(model.mass_kg @ (Jv @ model.gravity_m_s2)) if gravity else np.zeros(n)

    I0 = L @ L.transpose(0, 2, 1)
    wz = qd[:, None] * z
    w = wz.cumsum(axis=0)
    # w_{i-1} x (z_i qd_i) = -qd_i S(z_i) w_{i-1}
    wd = (-qd[:, None] * (Sz @ (w - wz)[:, :, None])[..., 0]).cumsum(axis=0)
    Sw = (w @ _SKEW).reshape(n, 3, 3)
    Swd = (wd @ _SKEW).reshape(n, 3, 3)
    P = np.concatenate(((o[1:] - o_prev)[:, :, None], rc[:, :, None]), axis=2)  # [D_i r_i]
    Iw = I0 @ w[:, :, None]
    wP = Sw @ P
    X = Sw @ np.concatenate((wP, Iw), axis=2)  # w x (w x D), w x (w x r), w x I w
    acc = Swd @ P + X[:, :, :2]  # origin and centre-of-mass terms
    a = acc[:, :, 0].cumsum(axis=0)
    F = model.mass_kg[:, None] * (a + acc[:, :, 1])
    N = (I0 @ wd[:, :, None])[..., 0] + X[:, :, 2]
    # Jw_i[:, j] = z_j for j <= i, so its projection is z_j . sum_{i>=j} N_i.
    N_tail = N[::-1].cumsum(axis=0)[::-1]
    c = (Jv @ F[:, :, None]).sum(axis=0)[:, 0] + (z * N_tail).sum(axis=1)
    return DynamicsTerms(M=M, c=c, g=g)


def inertia(model: SerialModel, q_rad: Any) -> np.ndarray:
    """Joint-space inertia matrix M(q) (n, n), armature G^2 Jm on the diagonal."""
    q = model.check_q(q_rad)
    return dynamics_terms(model, q, np.zeros(model.n), gravity=False).M


def gravload(model: SerialModel, q_rad: Any) -> np.ndarray:
    """Gravity load g(q): the joint torques that hold the arm static (n,)."""
    q = model.check_q(q_rad)
    z = np.zeros(model.n)
    return rne(model, q, z, z, motor=False, with_friction=False)


def coriolis(model: SerialModel, q_rad: Any, qd_rad_s: Any) -> np.ndarray:
    """Coriolis and centripetal matrix C(q, qd) (n, n) with ``C qd`` the velocity torques.

    Column j is obtained from RNE with velocity basis products, as the
    Toolbox does: ``C[:, j] = rne(q, e_j, 0)`` quadratic terms split so that
    ``C(q, qd) qd = rne(q, qd, 0) - g(q)`` (Corke 2017, section 9.1.2). Used
    for analysis only; the simulator uses the bias vector directly.
    """
    q = model.check_q(q_rad)
    qd = model.check_q(qd_rad_s, "qd_rad_s")
    n = model.n
    frames = link_frames(model, q)
    # C_ij = sum_k c_ijk qd_k with c from the quadratic form: evaluate the
    # velocity term at e_j, and at e_j + e_k to recover the cross terms.
    eye = np.eye(n)
    zero_g = np.zeros((1, 3))
    zeros = np.zeros((1, n))
    Cdiag = np.stack(
        [rne_rigid_batch(model, frames, eye[j][None], zeros, zero_g)[0] for j in range(n)],
        axis=1,
    )
    C = np.zeros((n, n))
    for j in range(n):
        C[:, j] += Cdiag[:, j] * qd[j]
        for k in range(j + 1, n):
            both = rne_rigid_batch(model, frames, (eye[j] + eye[k])[None], zeros, zero_g)[0]
            cross = 0.5 * (both - Cdiag[:, j] - Cdiag[:, k])
            C[:, j] += cross * qd[k]
            C[:, k] += cross * qd[j]
    return C


def forward_dynamics(
    model: SerialModel,
    q_rad: Any,
    qd_rad_s: Any,
    tau_Nm: Any,
    *,
    with_friction: bool = True,
    gravity: bool = True,
    coulomb_smoothing_rad_s: float | None = None,
    locked: np.ndarray | None = None,
) -> np.ndarray:
    """Joint accelerations: solve ``M(q) qdd = tau - C qd - g - friction``.

    Args:
        model: The arm.
        q_rad: Joint angles (n,).
        qd_rad_s: Joint velocities (n,).
        tau_Nm: Applied joint torques (n,).
        with_friction: Include friction.
        gravity: Include gravity.
        coulomb_smoothing_rad_s: See :func:`friction`.
        locked: Optional boolean mask (n,) of joints held at qdd = 0 (a
            stalled joint): the remaining joints obey the reduced system
            ``M_ff qdd_f = rhs_f`` (the constraint torque is whatever holds
            the locked joints).

    Returns:
        (n,) joint accelerations in rad/s^2.
    """
    q = model.check_q(q_rad)
    qd = model.check_q(qd_rad_s, "qd_rad_s")
    tau = model.check_q(tau_Nm, "tau_Nm")
    terms = dynamics_terms(model, q, qd, gravity=gravity)
    return solve_qdd(
        model,
        terms,
        qd,
        tau,
        with_friction=with_friction,
        coulomb_smoothing_rad_s=coulomb_smoothing_rad_s,
        locked=locked,
    )


def solve_qdd(
    model: SerialModel,
    terms: DynamicsTerms,
    qd: np.ndarray,
    tau: np.ndarray,
    *,
    with_friction: bool = True,
    coulomb_smoothing_rad_s: float | None = None,
    locked: np.ndarray | None = None,
    implicit_step_s: float = 0.0,
) -> np.ndarray:
    """Solve ``M qdd = tau - c - g - friction`` for precomputed terms.

    With ``implicit_step_s = h > 0`` the friction is taken at the end of the
    step, linearised: ``(M + h D) qdd = tau - c - g - f(qd)`` with
    ``D = d f / d qd`` (linearly implicit Euler, Hairer and Wanner, *Solving
    ODEs II*, section IV.9). This keeps the stiff smoothed Coulomb slope
    from making the explicit velocity update oscillate about qd = 0.

    Args:
        model: The arm.
        terms: :func:`dynamics_terms` at the current state.
        qd: Joint velocities (n,) (for friction).
        tau: Applied torques (n,).
        with_friction: Include friction.
        coulomb_smoothing_rad_s: See :func:`friction`.
        locked: Optional mask of joints held at qdd = 0 (see
            :func:`forward_dynamics`).
        implicit_step_s: Step h of a linearly implicit friction update (0: explicit).

    Returns:
        (n,) joint accelerations (the step's mean acceleration when implicit).
    """
    M = terms.M
    rhs = tau - terms.c - terms.g
    if with_friction:
        if implicit_step_s > 0 and coulomb_smoothing_rad_s is not None:
            f, slope = _smoothed_friction_and_slope(model, qd, coulomb_smoothing_rad_s)
            rhs = rhs - f
            M = M.copy()
            M.flat[:: model.n + 1] += implicit_step_s * slope
        else:
            rhs = rhs - friction(model, qd, coulomb_smoothing_rad_s)
    if locked is None or not np.any(locked):
        # M (+ h D) is symmetric positive definite: LAPACK's Cholesky solve
        # directly, without numpy.linalg's per-call checks.
        _, x, info = _dposv(M, rhs)
        return x if info == 0 else np.linalg.solve(M, rhs)
    free = ~np.asarray(locked, dtype=bool)
    qdd = np.zeros(model.n)
    if np.any(free):
        qdd[free] = np.linalg.solve(M[np.ix_(free, free)], rhs[free])
    return qdd


def kinetic_energy(model: SerialModel, q_rad: Any, qd_rad_s: Any) -> float:
    """Kinetic energy 0.5 qd^T M(q) qd of links and rotors (J)."""
    qd = model.check_q(qd_rad_s, "qd_rad_s")
    return float(0.5 * qd @ inertia(model, q_rad) @ qd)


def potential_energy(model: SerialModel, q_rad: Any) -> float:
    """Gravitational potential energy -sum_i m_i g . c_i(q) (J), base at zero."""
    T = link_frames(model, q_rad)
    c = T[1:, :3, 3] + np.einsum("nij,nj->ni", T[1:, :3, :3], model.r_com_m)
    return float(-np.sum(model.mass_kg * (c @ model.gravity_m_s2)))

"""Compiled (numba) dynamics kernel for the simulator's 1 kHz loop.

The numpy implementation in :mod:`robot_sim.dynamics` stays the reference;
this module computes the same quantities with scalar loops over the links,
compiled by numba, so that one control period costs a few microseconds
instead of ~100 us of numpy per-call overhead on 6-element arrays. The
tests compare the two on random states.

Algorithms (all in the base frame, standard DH frames of
:func:`robot_sim.kinematics.link_frames`; joint i turns about ``z_{i-1}``
through ``o_{i-1}``):

* **M(q)**: composite-rigid-body algorithm (Walker and Orin, "Efficient
  dynamic computer simulation of robotic mechanisms", ASME J. Dyn. Sys.
  Meas. Control 104, 1982; Featherstone, *Rigid Body Dynamics Algorithms*,
  2008, section 6.2). Sweeping from the tip, the composite body of links
  i..n is kept as its mass ``m``, first moment ``h = sum m_k c_k`` and
  inertia about the base origin ``J = sum I_k + m_k (|c_k|^2 E - c_k c_k^T)``.
  A unit rate of joint i moves it with ``w = z_{i-1}`` and
  ``v(x) = w x (x - o_{i-1})``, so its momentum is
  ``L = w x (h - m o_{i-1})`` and ``H_O = J w - h x (w x o_{i-1})``; the
  generalised force on joint j <= i is ``M_ji = z_{j-1} . (H_O - o_{j-1} x L)``.
  Armature ``G^2 Jm`` is added on the diagonal.
* **C(q, qd) qd and g(q)**: recursive Newton-Euler (Luh, Walker and Paul
  1980) at qdd = 0 without gravity, and at rest with gravity entering as
  the base acceleration ``-g``.
* **Friction**: the smoothed Toolbox model of
  :func:`robot_sim.dynamics.friction` (or the discontinuous sign).
* **Integration**: the plant's semi-implicit Euler with linearly implicit
  friction, or RK4, with stalled joints, torque clamping and joint stops, as
  in :class:`robot_sim.plant.Plant` (whose module documents the choices).
  The linear systems are solved by Cholesky (Golub and Van Loan, *Matrix
  Computations*, 4th ed., algorithm 4.2.1), falling back to Gaussian
  elimination with partial pivoting should a matrix not be positive
  definite.

Compilation uses ``cache=True`` so the machine code is compiled once and
loaded from numba's cache afterwards (first compile ~13 s CPU, a cached
import ~1 s); when no cache directory is writable (read-only installs) the
kernels are compiled in memory instead. The three entry points
(:func:`terms_kernel`, :func:`rne_kernel`, :func:`advance_kernel`) have
explicit signatures, so they are compiled or loaded when this module is
imported, never in the middle of a control period. Flags are passed as
plain booleans or floats (never literal constants) so that each helper is
compiled once.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from typing import Any

import numba as nb
import numpy as np
from numba import njit
from numba.core.errors import NumbaWarning

from robot_sim.dynamics import DynamicsTerms
from robot_sim.errors import RobotSimError
from robot_sim.model import SerialModel

INTEGRATOR_CODES = {"semi_implicit": 0, "rk4": 1}
"""Integrator names of :class:`robot_sim.plant.Plant` and their kernel codes."""


_PARAMS = nb.types.Array(nb.float64, 1, "C", readonly=True)
_VEC = nb.float64[::1]
_MAT = nb.float64[:, ::1]
_MASK = nb.boolean[::1]


def _jit(signature: Any = None) -> Callable[[Callable[..., Any]], Any]:
    # cache=True when a cache directory can be used; numba raises
    # RuntimeError("no locator available") at decoration when none is
    # writable, and then the kernel is compiled in memory instead.
    def wrap(fn: Callable[..., Any]) -> Any:
        args = () if signature is None else (signature,)
        try:
            with warnings.catch_warnings():
                # A cache that cannot be written is not an error here.
                warnings.simplefilter("ignore", NumbaWarning)
                return njit(*args, cache=True, nogil=True)(fn)
        except (RuntimeError, OSError):
            return njit(*args, cache=False, nogil=True)(fn)

    return wrap


# -- packed model parameters -------------------------------------------------
# One flat float64 array keeps the kernels' argument lists short (numba's
# per-argument dispatch cost is paid every period). Blocks of n unless noted.
_BLOCKS = (
    ("cos_alpha", 1),
    ("sin_alpha", 1),
    ("a", 1),
    ("d", 1),
    ("mass", 1),
    ("r_com", 3),
    ("inertia", 9),
    ("armature", 1),
    ("visc", 1),
    ("tc_pos", 1),
    ("tc_neg", 1),
    ("q_lo", 1),
    ("q_hi", 1),
    ("tau_max", 1),
)


def _make_params(model: SerialModel) -> np.ndarray:
    absG = np.abs(model.G)
    parts = {
        "cos_alpha": np.cos(model.alpha_rad),
        "sin_alpha": np.sin(model.alpha_rad),
        "a": model.a_m,
        "d": model.d_m,
        "mass": model.mass_kg,
        "r_com": model.r_com_m,
        "inertia": model.inertia_com_kgm2,
        "armature": model.armature_kgm2,
        # Friction constants as in dynamics._make_friction_consts.
        "visc": absG * model.B_Nms * absG,
        "tc_pos": absG * model.Tc_pos_Nm,
        "tc_neg": -absG * model.Tc_neg_Nm,
        "q_lo": model.qlim_rad[:, 0],
        "q_hi": model.qlim_rad[:, 1],
        "tau_max": model.tau_max_Nm,
    }
    flat = [np.asarray(parts[name], dtype=float).ravel() for name, _ in _BLOCKS]
    P = np.concatenate([*flat, model.gravity_m_s2])
    P.setflags(write=False)
    return P


def model_params(model: SerialModel) -> np.ndarray:
    """The model packed for the kernels (computed once per model, read-only).

    Layout: the blocks of ``_BLOCKS`` (n values each, 3n for ``r_com``, 9n
    for the row-major inertias), then the gravity vector (3).
    """
    return model.derived("numba_params", _make_params)


# Block offsets in units of n (r_com and inertia are 3 and 9 blocks wide).
_O_CA, _O_SA, _O_A, _O_D, _O_M, _O_RC = 0, 1, 2, 3, 4, 5
_O_I = 8
_O_ARM, _O_VISC, _O_TCP, _O_TCN, _O_QLO, _O_QHI, _O_TMAX = 17, 18, 19, 20, 21, 22, 23
_O_GRAV = 24  # followed by the 3 gravity components


# -- kernels --------------------------------------------------------------------
@_jit()
def _frames(P, n, q, R, o):
    # Base-frame rotation R[i] and origin o[i] of DH frame i (0 = base), the
    # recursion of kinematics._frames34: x' = c x + s y,
    # y' = ca (-s x + c y) + sa z, z' = -sa (-s x + c y) + ca z,
    # p' = p + d z + a x'.
    for r in range(3):
        o[0, r] = 0.0
        for col in range(3):
            R[0, r, col] = 1.0 if r == col else 0.0
    for i in range(n):
        ca = P[_O_CA * n + i]
        sa = P[_O_SA * n + i]
        a = P[_O_A * n + i]
        d = P[_O_D * n + i]
        c = math.cos(q[i])
        s = math.sin(q[i])
        for r in range(3):
            x = R[i, r, 0]
            y = R[i, r, 1]
            z = R[i, r, 2]
            u = c * x + s * y
            v = -s * x + c * y
            o[i + 1, r] = o[i, r] + d * z + a * u
            R[i + 1, r, 0] = u
            R[i + 1, r, 1] = ca * v + sa * z
            R[i + 1, r, 2] = -sa * v + ca * z


@_jit()
def _gravity(P, n):
    # The model's gravity vector (base frame).
    g0 = _O_GRAV * n
    return P[g0], P[g0 + 1], P[g0 + 2]


@_jit()
def _link_inertia(P, n, R, i, I0):
    # I0 = R Ic R^T of link i (frame i + 1) in the base frame.
    base = _O_I * n + 9 * i
    Rl = R[i + 1]
    for r in range(3):
        for col in range(3):
            acc = 0.0
            for k in range(3):
                for m in range(3):
                    acc += Rl[r, k] * P[base + 3 * k + m] * Rl[col, m]
            I0[r, col] = acc


@_jit()
def _com(P, n, R, o, i, rc):
    # Offset o_i -> c_i of link i's centre of mass in the base frame.
    base = _O_RC * n + 3 * i
    for r in range(3):
        rc[r] = (
            R[i + 1, r, 0] * P[base] + R[i + 1, r, 1] * P[base + 1] + R[i + 1, r, 2] * P[base + 2]
        )


@_jit()
def _crba(P, n, R, o, I0s, M):
    # Composite-rigid-body M(q) without armature (module docstring).
    mC = 0.0
    h = np.zeros(3)
    J = np.zeros((3, 3))
    rc = np.empty(3)
    Ho = np.empty(3)
    for i in range(n - 1, -1, -1):
        m = P[_O_M * n + i]
        _com(P, n, R, o, i, rc)
        cx = o[i + 1, 0] + rc[0]
        cy = o[i + 1, 1] + rc[1]
        cz = o[i + 1, 2] + rc[2]
        mC += m
        h[0] += m * cx
        h[1] += m * cy
        h[2] += m * cz
        c2 = cx * cx + cy * cy + cz * cz
        cv = (cx, cy, cz)
        for r in range(3):
            for col in range(3):
                J[r, col] += I0s[i, r, col] - m * cv[r] * cv[col]
            J[r, r] += m * c2
        # Unit rate of joint i: w = z_{i-1} about the axis through o_{i-1}.
        wx, wy, wz = R[i, 0, 2], R[i, 1, 2], R[i, 2, 2]
        px, py, pz = o[i, 0], o[i, 1], o[i, 2]
        # L = w x (h - mC p)
        ex, ey, ez = h[0] - mC * px, h[1] - mC * py, h[2] - mC * pz
        Lx, Ly, Lz = wy * ez - wz * ey, wz * ex - wx * ez, wx * ey - wy * ex
        # H_O = J w + h x v0 with v0 = -w x p
        vx, vy, vz = -(wy * pz - wz * py), -(wz * px - wx * pz), -(wx * py - wy * px)
        Ho[0] = J[0, 0] * wx + J[0, 1] * wy + J[0, 2] * wz + (h[1] * vz - h[2] * vy)
        Ho[1] = J[1, 0] * wx + J[1, 1] * wy + J[1, 2] * wz + (h[2] * vx - h[0] * vz)
        Ho[2] = J[2, 0] * wx + J[2, 1] * wy + J[2, 2] * wz + (h[0] * vy - h[1] * vx)
        for j in range(i + 1):
            # Moment about o_{j-1}: H_O - o_{j-1} x L, projected on z_{j-1}.
            qx, qy, qz = o[j, 0], o[j, 1], o[j, 2]
            nx = Ho[0] - (qy * Lz - qz * Ly)
            ny = Ho[1] - (qz * Lx - qx * Lz)
            nz = Ho[2] - (qx * Ly - qy * Lx)
            Mji = R[j, 0, 2] * nx + R[j, 1, 2] * ny + R[j, 2, 2] * nz
            M[j, i] = Mji
            M[i, j] = Mji


@_jit()
def _rne(P, n, R, o, I0s, qd, qdd, a0x, a0y, a0z, tau):
    # Base-frame Newton-Euler (the recursion of dynamics.rne_rigid_batch)
    # for one (qd, qdd); gravity enters as the base acceleration -g.
    F = np.empty((n, 3))
    Mo = np.empty((n, 3))  # N_i + c_i x F_i: link moment about the base origin
    rc = np.empty(3)
    wx = wy = wz = 0.0
    dx = dy = dz = 0.0  # angular acceleration
    ax, ay, az = a0x, a0y, a0z  # base acceleration
    for i in range(n):
        zx, zy, zz = R[i, 0, 2], R[i, 1, 2], R[i, 2, 2]
        s = qd[i]
        # wd_i = wd_{i-1} + z qdd_i + w_{i-1} x z qd_i ; w_i = w_{i-1} + z qd_i
        dx += zx * qdd[i] + (wy * zz - wz * zy) * s
        dy += zy * qdd[i] + (wz * zx - wx * zz) * s
        dz += zz * qdd[i] + (wx * zy - wy * zx) * s
        wx += zx * s
        wy += zy * s
        wz += zz * s
        # Origin acceleration a_i = a_{i-1} + wd x D + w x (w x D), D = o_i - o_{i-1}.
        Dx = o[i + 1, 0] - o[i, 0]
        Dy = o[i + 1, 1] - o[i, 1]
        Dz = o[i + 1, 2] - o[i, 2]
        tx, ty, tz = wy * Dz - wz * Dy, wz * Dx - wx * Dz, wx * Dy - wy * Dx
        ax += (dy * Dz - dz * Dy) + (wy * tz - wz * ty)
        ay += (dz * Dx - dx * Dz) + (wz * tx - wx * tz)
        az += (dx * Dy - dy * Dx) + (wx * ty - wy * tx)
        # Centre-of-mass acceleration and Newton's law.
        _com(P, n, R, o, i, rc)
        rx, ry, rz = rc[0], rc[1], rc[2]
        tx, ty, tz = wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx
        m = P[_O_M * n + i]
        Fx = m * (ax + (dy * rz - dz * ry) + (wy * tz - wz * ty))
        Fy = m * (ay + (dz * rx - dx * rz) + (wz * tx - wx * tz))
        Fz = m * (az + (dx * ry - dy * rx) + (wx * ty - wy * tx))
        # Euler: N = I wd + w x (I w).
        I0 = I0s[i]
        Iwx = I0[0, 0] * wx + I0[0, 1] * wy + I0[0, 2] * wz
        Iwy = I0[1, 0] * wx + I0[1, 1] * wy + I0[1, 2] * wz
        Iwz = I0[2, 0] * wx + I0[2, 1] * wy + I0[2, 2] * wz
        Nx = I0[0, 0] * dx + I0[0, 1] * dy + I0[0, 2] * dz + (wy * Iwz - wz * Iwy)
        Ny = I0[1, 0] * dx + I0[1, 1] * dy + I0[1, 2] * dz + (wz * Iwx - wx * Iwz)
        Nz = I0[2, 0] * dx + I0[2, 1] * dy + I0[2, 2] * dz + (wx * Iwy - wy * Iwx)
        cx, cy, cz = o[i + 1, 0] + rx, o[i + 1, 1] + ry, o[i + 1, 2] + rz
        F[i, 0], F[i, 1], F[i, 2] = Fx, Fy, Fz
        Mo[i, 0] = Nx + (cy * Fz - cz * Fy)
        Mo[i, 1] = Ny + (cz * Fx - cx * Fz)
        Mo[i, 2] = Nz + (cx * Fy - cy * Fx)
    # Inward: moment of links i..n about o_{i-1}, projected on z_{i-1}.
    fx = fy = fz = 0.0
    mx = my = mz = 0.0
    for i in range(n - 1, -1, -1):
        fx += F[i, 0]
        fy += F[i, 1]
        fz += F[i, 2]
        mx += Mo[i, 0]
        my += Mo[i, 1]
        mz += Mo[i, 2]
        px, py, pz = o[i, 0], o[i, 1], o[i, 2]
        nx = mx - (py * fz - pz * fy)
        ny = my - (pz * fx - px * fz)
        nz = mz - (px * fy - py * fx)
        tau[i] = R[i, 0, 2] * nx + R[i, 1, 2] * ny + R[i, 2, 2] * nz


@_jit()
def _placed_links(P, n, q):
    # The links at q: frame rotations R (n + 1, 3, 3), origins o (n + 1, 3)
    # and each link's inertia about its centre of mass in base axes I0s
    # (n, 3, 3), what both the mass matrix and the Newton-Euler pass start from.
    R = np.empty((n + 1, 3, 3))
    o = np.empty((n + 1, 3))
    _frames(P, n, q, R, o)
    I0s = np.empty((n, 3, 3))
    for i in range(n):
        _link_inertia(P, n, R, i, I0s[i])
    return R, o, I0s


@_jit()
def _terms(P, n, q, qd, with_gravity, M, c, g):
    R, o, I0s = _placed_links(P, n, q)
    _crba(P, n, R, o, I0s, M)
    for j in range(n):
        M[j, j] += P[_O_ARM * n + j]
    zero = np.zeros(n)
    _rne(P, n, R, o, I0s, qd, zero, 0.0, 0.0, 0.0, c)
    if with_gravity:
        gx, gy, gz = _gravity(P, n)
        _rne(P, n, R, o, I0s, zero, zero, -gx, -gy, -gz, g)
    else:
        g[:] = 0.0


@_jit(nb.void(_PARAMS, _VEC, _VEC, nb.boolean, _MAT, _VEC, _VEC))
def terms_kernel(P, q, qd, with_gravity, M, c, g):
    """Fill M (n, n), c = C(q, qd) qd (n,) and g (n,) in place (packed model P)."""
    _terms(P, q.shape[0], q, qd, with_gravity, M, c, g)


@_jit()
def _friction(P, n, qd, v_s, f):
    # Torque the motors supply against friction (dynamics.friction); the
    # smoothed sign tanh(qd / v_s), or for v_s = 0 the discontinuous one.
    for j in range(n):
        if v_s > 0.0:
            s = math.tanh(qd[j] / v_s)
        elif qd[j] > 0:
            s = 1.0
        elif qd[j] < 0:
            s = -1.0
        else:
            s = 0.0
        tc = P[_O_TCP * n + j] if s >= 0 else P[_O_TCN * n + j]
        f[j] = P[_O_VISC * n + j] * qd[j] + tc * s


@_jit(nb.void(_PARAMS, _VEC, _VEC, _VEC, *(nb.boolean,) * 3, nb.float64, _VEC))
def rne_kernel(P, q, qd, qdd, with_gravity, motor, with_friction, v_s, tau):
    """Inverse dynamics with armature and friction into ``tau`` (dynamics.rne)."""
    n = q.shape[0]
    R, o, I0s = _placed_links(P, n, q)
    gx, gy, gz = _gravity(P, n) if with_gravity else (0.0, 0.0, 0.0)
    _rne(P, n, R, o, I0s, qd, qdd, -gx, -gy, -gz, tau)
    if motor:
        for j in range(n):
            tau[j] += P[_O_ARM * n + j] * qdd[j]
    if with_friction:
        f = np.empty(n)
        _friction(P, n, qd, v_s, f)
        for j in range(n):
            tau[j] += f[j]


@_jit()
def _solve_spd(A, b, x):
    # Cholesky A = L L^T in a copy, then two triangular solves. Returns
    # False (x untouched) when A is not positive definite.
    m = A.shape[0]
    L = np.zeros((m, m))
    for j in range(m):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, m):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
    y = np.empty(m)
    for i in range(m):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
    for i in range(m - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, m):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]
    return True


@_jit()
def _solve_lu(A, b, x):
    # Gaussian elimination with partial pivoting (the general fallback).
    m = A.shape[0]
    U = A.copy()
    y = b.copy()
    for k in range(m):
        p = k
        for i in range(k + 1, m):
            if abs(U[i, k]) > abs(U[p, k]):
                p = i
        if p != k:
            for j in range(m):
                U[k, j], U[p, j] = U[p, j], U[k, j]
            y[k], y[p] = y[p], y[k]
        for i in range(k + 1, m):
            f = U[i, k] / U[k, k]
            for j in range(k, m):
                U[i, j] -= f * U[k, j]
            y[i] -= f * y[k]
    for i in range(m - 1, -1, -1):
        s = y[i]
        for j in range(i + 1, m):
            s -= U[i, j] * x[j]
        x[i] = s / U[i, i]


@_jit()
def _qdd(P, n, qd, tau, M, c, g, opts, implicit_h, locked, qdd):
    # dynamics.solve_qdd: (M + h D) qdd = tau - c - g - f(qd), stalled
    # joints held at qdd = 0 (reduced system on the free joints).
    # opts = (with_gravity, with_friction, v_s, any_locked).
    _, with_friction, v_s, any_locked = opts
    A = M.copy()
    rhs = np.empty(n)
    for j in range(n):
        rhs[j] = tau[j] - c[j] - g[j]
    if with_friction:
        f = np.empty(n)
        _friction(P, n, qd, v_s, f)
        for j in range(n):
            rhs[j] -= f[j]
            if implicit_h > 0.0:
                th = math.tanh(qd[j] / v_s)
                tc = P[_O_TCP * n + j] if th >= 0 else P[_O_TCN * n + j]
                slope = P[_O_VISC * n + j] + tc * (1.0 - th * th) / v_s
                A[j, j] += implicit_h * slope
    if not any_locked:
        if not _solve_spd(A, rhs, qdd):
            _solve_lu(A, rhs, qdd)
        return
    idx = np.empty(n, np.int64)
    m = 0
    for j in range(n):
        qdd[j] = 0.0
        if not locked[j]:
            idx[m] = j
            m += 1
    if m == 0:
        return
    Af = np.empty((m, m))
    bf = np.empty(m)
    for a in range(m):
        bf[a] = rhs[idx[a]]
        for b in range(m):
            Af[a, b] = A[idx[a], idx[b]]
    xf = np.empty(m)
    if not _solve_spd(Af, bf, xf):
        _solve_lu(Af, bf, xf)
    for a in range(m):
        qdd[idx[a]] = xf[a]


@_jit()
def _eval_qdd(P, n, q, qd, tau, opts, implicit_h, locked, qdd):
    # Terms at (q, qd), then the accelerations.
    M = np.empty((n, n))
    c = np.empty(n)
    g = np.empty(n)
    _terms(P, n, q, qd, opts[0], M, c, g)
    _qdd(P, n, qd, tau, M, c, g, opts, implicit_h, locked, qdd)


@_jit()
def _semi_implicit_step(P, n, q, qd, tau, h, opts, locked, use_terms, terms, a):
    # qd += h qdd (friction linearly implicit); q += h qd (in place).
    # terms = (M, c, g) at (q, qd), used when use_terms.
    if not use_terms:
        _eval_qdd(P, n, q, qd, tau, opts, h, locked, a)
    else:
        _qdd(P, n, qd, tau, terms[0], terms[1], terms[2], opts, h, locked, a)
    for j in range(n):
        qd[j] += h * a[j]
        q[j] += h * qd[j]


@_jit()
def _rk4_step(P, n, q, qd, tau, h, opts, locked, use_terms, terms, a1):
    # Classical RK4 on (q, qd) with explicit friction (in place).
    if not use_terms:
        _eval_qdd(P, n, q, qd, tau, opts, 0.0, locked, a1)
    else:
        _qdd(P, n, qd, tau, terms[0], terms[1], terms[2], opts, 0.0, locked, a1)
    a2 = np.empty(n)
    a3 = np.empty(n)
    a4 = np.empty(n)
    k2q = qd + 0.5 * h * a1
    _eval_qdd(P, n, q + 0.5 * h * qd, k2q, tau, opts, 0.0, locked, a2)
    k3q = qd + 0.5 * h * a2
    _eval_qdd(P, n, q + 0.5 * h * k2q, k3q, tau, opts, 0.0, locked, a3)
    k4q = qd + h * a3
    _eval_qdd(P, n, q + h * k3q, k4q, tau, opts, 0.0, locked, a4)
    for j in range(n):
        q[j] += h / 6.0 * (qd[j] + 2 * k2q[j] + 2 * k3q[j] + k4q[j])
        qd[j] += h / 6.0 * (a1[j] + 2 * a2[j] + 2 * a3[j] + a4[j])


@_jit()
def _stop_at_limits(P, n, q, qd, joint_limit):
    # Hard stops: clamp, zero the velocity into the stop, latch the flag.
    for j in range(n):
        lo = P[_O_QLO * n + j]
        hi = P[_O_QHI * n + j]
        if q[j] < lo:
            joint_limit[j] = True
            q[j] = lo
            if qd[j] < 0:
                qd[j] = 0.0
        elif q[j] > hi:
            joint_limit[j] = True
            q[j] = hi
            if qd[j] > 0:
                qd[j] = 0.0


_B = nb.boolean


@_jit(
    nb.void(
        *(_PARAMS, _VEC, _VEC, _VEC, nb.float64, nb.int64, nb.int64),
        *(_B, _B, nb.float64, _B, _B, _MAT, _VEC, _VEC),
        *(_MASK, _MASK, _MASK, _VEC, _VEC, _VEC),
    )
)
def advance_kernel(
    P,
    q_in,
    qd_in,
    tau_cmd,
    dt,
    n_substeps,
    integrator,
    with_gravity,
    with_friction,
    v_s,
    enforce_limits,
    have_terms,
    M0,
    c0,
    g0,
    stalled,
    torque_saturated,
    joint_limit,
    q_out,
    qd_out,
    tau_out,
):
    """One control period of :meth:`robot_sim.plant.Plant.advance`.

    Clamps ``tau_cmd`` into ``tau_out`` (or-ing ``torque_saturated``),
    integrates ``n_substeps`` steps of h = dt / n_substeps (``integrator``
    0: semi-implicit Euler, 1: RK4) from (``q_in``, ``qd_in``) into
    (``q_out``, ``qd_out``), holding stalled joints and stopping at the
    joint limits (or-ing ``joint_limit``). ``M0, c0, g0`` are the terms at
    the initial state when ``have_terms``.
    """
    n = q_in.shape[0]
    for j in range(n):
        lim = P[_O_TMAX * n + j]
        t = tau_cmd[j]
        if abs(t) > lim:
            torque_saturated[j] = True
            t = lim if t > 0 else -lim
        tau_out[j] = t
    n_locked = 0
    for j in range(n):
        n_locked += stalled[j]
    any_locked = n_locked > 0
    opts = (with_gravity, with_friction, v_s, any_locked)
    h = dt / n_substeps
    q = q_out
    qd = qd_out
    q[:] = q_in
    qd[:] = qd_in
    a = np.empty(n)
    terms = (M0, c0, g0)
    for sub in range(n_substeps):
        first = have_terms and sub == 0
        if integrator == 0:
            _semi_implicit_step(P, n, q, qd, tau_out, h, opts, stalled, first, terms, a)
        else:
            _rk4_step(P, n, q, qd, tau_out, h, opts, stalled, first, terms, a)
        if any_locked:
            for j in range(n):
                if stalled[j]:
                    qd[j] = 0.0
        if enforce_limits:
            _stop_at_limits(P, n, q, qd, joint_limit)


# -- Python entry points -----------------------------------------------------------
def _vec(model: SerialModel, value: Any, name: str) -> np.ndarray:
    return np.ascontiguousarray(model.check_q(value, name), dtype=float)


def dynamics_terms_fast(
    model: SerialModel, q: np.ndarray, qd: np.ndarray, *, gravity: bool = True
) -> DynamicsTerms:
    """M(q), C(q, qd) qd and g(q), as :func:`robot_sim.dynamics.dynamics_terms`.

    Composite-rigid-body M and Newton-Euler bias (module docstring). Like the
    reference, the inner-loop entry point does not re-validate its inputs
    beyond making them contiguous float arrays.

    Args:
        model: The arm.
        q: Joint angles (n,).
        qd: Joint velocities (n,).
        gravity: Include gravity.

    Returns:
        The :class:`~robot_sim.dynamics.DynamicsTerms`.
    """
    n = model.n
    M = np.empty((n, n))
    c = np.empty(n)
    g = np.empty(n)
    terms_kernel(
        model_params(model),
        np.ascontiguousarray(q, dtype=float),
        np.ascontiguousarray(qd, dtype=float),
        bool(gravity),
        M,
        c,
        g,
    )
    return DynamicsTerms(M=M, c=c, g=g)


def rne_fast(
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
    """Inverse dynamics, same arguments and result as :func:`robot_sim.dynamics.rne`.

    ``tau = M_rigid(q) qdd + C(q, qd) qd + g(q) + G^2 Jm qdd + friction(qd)``
    by one Newton-Euler pass (Luh, Walker and Paul 1980).

    Raises:
        RobotSimError: Bad vector shapes or values, or a non-positive smoothing.
    """
    q = _vec(model, q_rad, "q_rad")
    qd = _vec(model, qd_rad_s, "qd_rad_s")
    qdd = _vec(model, qdd_rad_s2, "qdd_rad_s2")
    if coulomb_smoothing_rad_s is not None and not coulomb_smoothing_rad_s > 0:
        raise RobotSimError("smoothing_rad_s", "must be positive or None")
    tau = np.empty(model.n)
    rne_kernel(
        model_params(model),
        q,
        qd,
        qdd,
        bool(gravity),
        bool(motor),
        bool(with_friction),
        0.0 if coulomb_smoothing_rad_s is None else float(coulomb_smoothing_rad_s),
        tau,
    )
    return tau


def _warm_up() -> None:
    # Explicit signatures already compiled the kernels; one call of each
    # also checks at import that the machine code runs.
    from robot_sim.puma560 import puma560_model

    model = puma560_model()
    z = np.zeros(model.n)
    dynamics_terms_fast(model, z, z)
    rne_fast(model, z, z, z)


_warm_up()

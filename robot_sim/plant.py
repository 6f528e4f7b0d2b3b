"""The simulated arm: dynamics integration, limits and injected faults.

Numerical choices (documented because they shape the behaviour):

* **Integrator.** The torque is held constant over each control period
  (zero-order hold, as a DAC would) and the state is advanced by
  ``n_substeps`` steps of either semi-implicit (symplectic) Euler,
  ``qd += h qdd(q, qd); q += h qd`` (Hairer, Lubich and Wanner, *Geometric
  Numerical Integration*, 2006, section I.1.2; first order, and since the
  arm's velocity terms make the system non-separable in (q, qd) its energy
  error is O(h), ~0.2 % of the kinetic energy over 1 s of free fall at
  h = 1 ms), or classical RK4 (fourth order) for analysis.
* **Coulomb friction without chatter.** The Toolbox's sign(qd) is replaced by
  ``tanh(qd / v_s)`` with ``v_s = 0.01 rad/s`` by default (a smoothed sign,
  e.g. Andersson, Soderberg and Bjorklund, "Friction models for sliding
  dry, viscous and hydrodynamic lubricated contacts", 2007). Its slope
  ``|G| Tc / v_s`` is stiff: ``h * slope / M_jj`` reaches ~1.2 for joint 1
  at qr with h = 1 ms, where an explicit velocity update would flip the
  sign of qd every step (chatter). The semi-implicit step therefore takes
  friction linearly implicitly, ``(M + h D) dqd = h (tau - c - g - f)``
  with ``D = df/dqd``, which damps instead of overshooting for any slope.
  The price of the smoothing is a creep velocity below ~v_s under
  sub-breakaway torque.
* **Joint limits** are hard stops: a joint reaching its limit is clamped
  there, its velocity into the stop is zeroed and a latched fault flag is
  raised.
* **Torque limits**: commands are clamped to +-tau_max; saturation raises a
  latched flag.
* **Stalled joint** (fault injection): the joint is locked (qd = qdd = 0)
  whatever the torque; the other joints move under the reduced dynamics.
* **Kernel.** By default the dynamics and the whole integration period run
  in the compiled kernel of :mod:`robot_sim.dynamics_fast` (numba), which
  implements exactly the steps above; ``fast_dynamics=False`` selects the
  numpy reference of :mod:`robot_sim.dynamics` (also used, silently, when
  numba is not installed; :attr:`Plant.dynamics_kernel` tells which runs).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import numpy as np

from robot_sim.dynamics import DynamicsTerms, dynamics_terms, solve_qdd
from robot_sim.errors import RobotSimError
from robot_sim.model import SerialModel

INTEGRATORS = ("semi_implicit", "rk4")
"""Names accepted by :class:`Plant` ``integrator``."""


@dataclass
class PlantFaults:
    """Latched fault flags of the plant (cleared by :meth:`clear`).

    Attributes:
        joint_limit: Per joint, a position limit was hit.
        torque_saturated: Per joint, the command exceeded the torque limit.
        stalled: Per joint, the stall fault switch is on (not latched).
    """

    joint_limit: np.ndarray
    torque_saturated: np.ndarray
    stalled: np.ndarray

    @property
    def any(self) -> bool:
        """True when any flag is set."""
        return bool(self.joint_limit.any() or self.torque_saturated.any() or self.stalled.any())

    def clear(self) -> None:
        """Reset the latched flags (stall switches stay as they are)."""
        self.joint_limit[:] = False
        self.torque_saturated[:] = False


@dataclass
class Plant:
    """State and integration of the simulated Puma.

    Args:
        model: The arm.
        q_rad: Initial joint angles.
        qd_rad_s: Initial joint velocities (default zero).
        integrator: "semi_implicit" or "rk4".
        n_substeps: Integration steps per control period.
        coulomb_smoothing_rad_s: v_s of the smoothed sign (see module doc).
        with_friction: Simulate friction.
        gravity: Simulate gravity.
        enforce_limits: Clamp at the joint limits (off only for analysis).
        fast_dynamics: Use the compiled kernel (False: the numpy reference).
    """

    model: SerialModel
    q_rad: np.ndarray
    qd_rad_s: np.ndarray | None = None
    integrator: str = "semi_implicit"
    n_substeps: int = 1
    coulomb_smoothing_rad_s: float = 0.01
    with_friction: bool = True
    gravity: bool = True
    enforce_limits: bool = True
    fast_dynamics: bool = True
    faults: PlantFaults = field(init=False)
    last_tau_Nm: np.ndarray = field(init=False)
    _fast: ModuleType | None = field(init=False, repr=False, compare=False, default=None)

    def __post_init__(self) -> None:
        n = self.model.n
        self.q_rad = self.model.check_q(self.q_rad).copy()
        self.qd_rad_s = (
            np.zeros(n)
            if self.qd_rad_s is None
            else self.model.check_q(self.qd_rad_s, "qd_rad_s").copy()
        )
        if self.integrator not in INTEGRATORS:
            raise RobotSimError("integrator", f"unknown {self.integrator!r}; use {INTEGRATORS}")
        if int(self.n_substeps) != self.n_substeps or self.n_substeps < 1:
            raise RobotSimError(
                "n_substeps", f"must be a positive integer, got {self.n_substeps!r}"
            )
        if not self.coulomb_smoothing_rad_s > 0:
            raise RobotSimError("coulomb_smoothing_rad_s", "must be positive")
        self.faults = PlantFaults(np.zeros(n, bool), np.zeros(n, bool), np.zeros(n, bool))
        self.last_tau_Nm = np.zeros(n)
        self._fast = _fast_module() if self.fast_dynamics else None

    def _kernel(self) -> ModuleType | None:
        # Read per call, like the other settings, so that changing
        # fast_dynamics, integrator or model on a live plant takes effect.
        if not self.fast_dynamics:
            return None
        if self._fast is None:
            self._fast = _fast_module()
        return self._fast

    @property
    def dynamics_kernel(self) -> str:
        """Which kernel runs: "numba" (compiled) or "numpy" (the reference)."""
        return "numpy" if self._kernel() is None else "numba"

    def _joint(self, j: int) -> int:
        if not (isinstance(j, int | np.integer) and 0 <= j < self.model.n):
            raise RobotSimError("joint", f"index must be 0..{self.model.n - 1}, got {j!r}")
        return int(j)

    def stall_joint(self, j: int, stalled: bool = True) -> None:
        """Fault switch: lock joint j (0-based) in place, or release it."""
        j = self._joint(j)
        self.faults.stalled[j] = stalled
        if stalled:
            self.qd_rad_s[j] = 0.0

    def terms(self) -> DynamicsTerms:
        """Dynamics terms at the current state (shared with the controllers)."""
        fast = self._kernel()
        if fast is not None:
            # dynamics_terms_fast without its argument handling (inner loop).
            n = self.model.n
            M, c, g = np.empty((n, n)), np.empty(n), np.empty(n)
            fast.terms_kernel(
                fast.model_params(self.model),
                np.ascontiguousarray(self.q_rad, dtype=float),
                np.ascontiguousarray(self.qd_rad_s, dtype=float),
                bool(self.gravity),
                M,
                c,
                g,
            )
            return DynamicsTerms(M=M, c=c, g=g)
        return dynamics_terms(self.model, self.q_rad, self.qd_rad_s, gravity=self.gravity)

    def _qdd(
        self,
        q: np.ndarray,
        qd: np.ndarray,
        tau: np.ndarray,
        terms: DynamicsTerms | None = None,
        implicit_step_s: float = 0.0,
        locked: np.ndarray | None = None,
    ) -> np.ndarray:
        if terms is None:
            terms = dynamics_terms(self.model, q, qd, gravity=self.gravity)
        return solve_qdd(
            self.model,
            terms,
            qd,
            tau,
            with_friction=self.with_friction,
            coulomb_smoothing_rad_s=self.coulomb_smoothing_rad_s,
            locked=locked,
            implicit_step_s=implicit_step_s,
        )

    def clamp_torque(self, tau_cmd_Nm: np.ndarray) -> np.ndarray:
        """Clamp a command to the motor limits, flagging saturated joints."""
        lim = self.model.tau_max_Nm
        sat = np.abs(tau_cmd_Nm) > lim
        if sat.any():
            self.faults.torque_saturated |= sat
            return np.clip(tau_cmd_Nm, -lim, lim)
        return tau_cmd_Nm

    def advance(
        self, tau_cmd_Nm: np.ndarray, dt_s: float, terms: DynamicsTerms | None = None
    ) -> np.ndarray:
        """Hold a torque command for dt and integrate the arm.

        Args:
            tau_cmd_Nm: Commanded joint torques (clamped here).
            dt_s: Control period.
            terms: :meth:`terms` at the current state, if already computed
                (saves one evaluation per period).

        Returns:
            The torques actually applied (after clamping).
        """
        fast = self._kernel()
        if fast is not None:
            return self._advance_fast(fast, tau_cmd_Nm, dt_s, terms)
        tau = self.clamp_torque(np.asarray(tau_cmd_Nm, dtype=float))
        self.last_tau_Nm = tau
        h = dt_s / self.n_substeps
        q, qd = self.q_rad, self.qd_rad_s
        stalled = self.faults.stalled
        locked = stalled.copy() if stalled.any() else None
        for sub in range(self.n_substeps):
            first = terms if sub == 0 else None
            if self.integrator == "semi_implicit":
                qd = qd + h * self._qdd(q, qd, tau, first, implicit_step_s=h, locked=locked)
                q = q + h * qd
            else:
                k1q, k1v = qd, self._qdd(q, qd, tau, first, locked=locked)
                k2q = qd + 0.5 * h * k1v
                k2v = self._qdd(q + 0.5 * h * k1q, k2q, tau, locked=locked)
                k3q = qd + 0.5 * h * k2v
                k3v = self._qdd(q + 0.5 * h * k2q, k3q, tau, locked=locked)
                k4q = qd + h * k3v
                k4v = self._qdd(q + h * k3q, k4q, tau, locked=locked)
                q = q + h / 6.0 * (k1q + 2 * k2q + 2 * k3q + k4q)
                qd = qd + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
            if locked is not None:
                qd = np.where(locked, 0.0, qd)
            if self.enforce_limits:
                q, qd = self._stop_at_limits(q, qd)
        self.q_rad, self.qd_rad_s = q, qd
        return tau

    def _advance_fast(
        self, fast: ModuleType, tau_cmd_Nm: Any, dt_s: float, terms: DynamicsTerms | None
    ) -> np.ndarray:
        # The same period as the reference path of advance(), in one call.
        n = self.model.n
        tau_cmd = np.ascontiguousarray(tau_cmd_Nm, dtype=float)
        if tau_cmd.shape != (n,):
            raise RobotSimError(
                "tau_cmd_Nm", f"expected {n} joint torques, got shape {tau_cmd.shape}"
            )
        if terms is None:
            M0, c0, g0 = np.empty((n, n)), np.empty(n), np.empty(n)  # not read
        else:
            M0, c0, g0 = terms.M, terms.c, terms.g
        q, qd, tau = np.empty(n), np.empty(n), np.empty(n)
        f = self.faults
        fast.advance_kernel(
            fast.model_params(self.model),
            np.ascontiguousarray(self.q_rad, dtype=float),
            np.ascontiguousarray(self.qd_rad_s, dtype=float),
            tau_cmd,
            float(dt_s),
            int(self.n_substeps),
            fast.INTEGRATOR_CODES[self.integrator],
            bool(self.gravity),
            bool(self.with_friction),
            float(self.coulomb_smoothing_rad_s),
            bool(self.enforce_limits),
            terms is not None,
            np.ascontiguousarray(M0, dtype=float),
            np.ascontiguousarray(c0, dtype=float),
            np.ascontiguousarray(g0, dtype=float),
            f.stalled,
            f.torque_saturated,
            f.joint_limit,
            q,
            qd,
            tau,
        )
        self.q_rad, self.qd_rad_s, self.last_tau_Nm = q, qd, tau
        return tau

    def _stop_at_limits(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lo = self.model.qlim_rad[:, 0]
        hi = self.model.qlim_rad[:, 1]
        below = q < lo
        above = q > hi
        out = below | above
        if out.any():
            self.faults.joint_limit |= out
            q = np.clip(q, lo, hi)
            qd = np.where((below & (qd < 0)) | (above & (qd > 0)), 0.0, qd)
        return q, qd


@functools.cache
def _fast_module() -> ModuleType | None:
    # Imported on first use so that numba (and its compiled-code cache) is
    # only loaded by programs that simulate.
    try:
        from robot_sim import dynamics_fast
    except ImportError:
        return None
    return dynamics_fast

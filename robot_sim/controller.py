"""Per-joint digital PD/PID controllers, the USP of the paper's Fig. 3.

Each joint runs an independent discrete PID at the sampling period dt
(paper section IV.A: "The USP implements joint digital controllers, one per
joint ... executes periodically with a pre-specified sampling time"):

``u_k = Kp e_k + Ki dt sum_{i<=k} e_i + Kd (qd_ref_k - qd_k) + ff_k``

with ``e = q_ref - q`` (backward-rectangle integral, Franklin, Powell and
Workman, *Digital Control of Dynamic Systems*, 3rd ed., section 6.3) and
conditional integration as anti-windup (the integrator is frozen while the
command saturates in the direction of the error). The optional feedforward
is the gravity load g(q) of the model (a "PD plus gravity compensation"
controller, Siciliano et al. 2009, section 8.5.2), evaluated at the measured
configuration.

Gains are chosen per joint from the nominal joint inertia so that every
joint has the same closed-loop natural frequency: ``Kp = J w^2``,
``Kd = 2 zeta J w`` (critically damped second-order loop).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from robot_sim.dynamics import gravload, inertia
from robot_sim.errors import RobotSimError
from robot_sim.model import SerialModel
from robot_sim.trajectory import Reference


@dataclass(frozen=True)
class PIDGains:
    """Per-joint gains (arrays of shape (n,)).

    Attributes:
        kp_Nm_rad: Proportional gain.
        kd_Nms_rad: Derivative gain (on the velocity error).
        ki_Nm_rads: Integral gain.
        i_limit_Nm: Magnitude bound of the integral contribution.
    """

    kp_Nm_rad: np.ndarray
    kd_Nms_rad: np.ndarray
    ki_Nm_rads: np.ndarray
    i_limit_Nm: np.ndarray


def default_gains(
    model: SerialModel,
    omega_rad_s: float = 30.0,
    zeta: float = 1.0,
    ki_ratio_per_s: float = 0.0,
    q_nominal_rad: np.ndarray | None = None,
) -> PIDGains:
    """Gains giving every joint the natural frequency ``omega_rad_s``.

    Args:
        model: The arm.
        omega_rad_s: Closed-loop natural frequency (must satisfy
            ``omega dt << 1`` for the 1 ms loop; 30 rad/s gives 0.03).
        zeta: Damping ratio.
        ki_ratio_per_s: ``Ki = ki_ratio * Kp`` (0 gives PD).
        q_nominal_rad: Configuration whose inertia diagonal sets J
            (default: the model's "qr" pose or zeros).

    Returns:
        PIDGains with an integral bound of 20 % of the torque limit.
    """
    if omega_rad_s <= 0 or zeta <= 0 or ki_ratio_per_s < 0:
        raise RobotSimError("gains", "omega and zeta must be positive, ki_ratio non-negative")
    if q_nominal_rad is None:
        q_nominal_rad = model.poses.get("qr", np.zeros(model.n))
    J = np.diag(inertia(model, q_nominal_rad))
    kp = J * omega_rad_s**2
    return PIDGains(
        kp_Nm_rad=kp,
        kd_Nms_rad=2.0 * zeta * J * omega_rad_s,
        ki_Nm_rads=ki_ratio_per_s * kp,
        i_limit_Nm=0.2 * model.tau_max_Nm,
    )


@dataclass
class JointControllers:
    """The bank of n joint PID controllers with optional gravity feedforward.

    Args:
        model: The arm (for gravity feedforward and torque limits).
        gains: Per-joint gains.
        dt_s: Sampling period.
        gravity_feedforward: Add g(q) to the command.
    """

    model: SerialModel
    gains: PIDGains
    dt_s: float = 1e-3
    gravity_feedforward: bool = True
    _integral: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.dt_s > 0:
            raise RobotSimError("dt_s", f"must be positive, got {self.dt_s!r}")
        for name in ("kp_Nm_rad", "kd_Nms_rad", "ki_Nm_rads", "i_limit_Nm"):
            v = np.asarray(getattr(self.gains, name), dtype=float)
            if v.shape != (self.model.n,) or np.any(v < 0) or not np.all(np.isfinite(v)):
                raise RobotSimError(f"gains.{name}", "must be n finite non-negative numbers")
        self._integral = np.zeros(self.model.n)

    def reset(self) -> None:
        """Clear the integrators (e.g. after a fault)."""
        self._integral[:] = 0.0

    def command(
        self,
        q_rad: np.ndarray,
        qd_rad_s: np.ndarray,
        ref: Reference,
        g_Nm: np.ndarray | None = None,
    ) -> np.ndarray:
        """Motor torque command for one sampling period (before clamping).

        Args:
            q_rad: Measured joint positions (encoders).
            qd_rad_s: Measured joint velocities.
            ref: The reference read from the ring buffer this period.
            g_Nm: Gravity load at ``q_rad`` if already known (else computed).

        Returns:
            (n,) joint torques in N.m.
        """
        g = self.gains
        e = ref.q_rad - q_rad
        u = g.kp_Nm_rad * e + g.kd_Nms_rad * (ref.qd_rad_s - qd_rad_s)
        if self.gravity_feedforward:
            u = u + (gravload(self.model, q_rad) if g_Nm is None else g_Nm)
        if np.any(g.ki_Nm_rads):
            trial = self._integral + g.ki_Nm_rads * e * self.dt_s
            trial = np.clip(trial, -g.i_limit_Nm, g.i_limit_Nm)
            # Conditional integration: do not wind up into a saturated output.
            sat = np.abs(u + trial) > self.model.tau_max_Nm
            winding = sat & (np.sign(e) == np.sign(u + trial))
            self._integral = np.where(winding, self._integral, trial)
            u = u + self._integral
        return u

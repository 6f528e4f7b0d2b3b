"""The Unimation Puma 560 as data, and a small facade over the free algorithms.

Kinematic and dynamic parameters follow Peter Corke's Robotics Toolbox model
``roboticstoolbox/models/DH/Puma560.py`` (standard DH, with the pedestal
height in d1), whose sources are:

* P. Corke and B. Armstrong-Helouvry, "A search for consensus among model
  parameters reported for the PUMA 560 robot", Proc. IEEE ICRA 1994,
  pp. 1608-1613 (kinematics, link inertial parameters, motor and friction
  data), built on
* B. Armstrong, O. Khatib and J. Burdick, "The explicit dynamic model and
  inertial parameters of the PUMA 560 arm", Proc. IEEE ICRA 1986,
  pp. 510-518 (masses, centres of mass, inertias);
* joint limits from Wang and Chen, IEEE Trans. Robotics and Automation 7(4),
  1991, as used by the Toolbox.

Notes carried over from the Toolbox model: m1 = 0 (Armstrong found no value
and it does not enter tau1 once the inertia is taken about the link frame);
gear ratios of joints 1 and 3 are negative; Coulomb friction is two-sided
(``Tc = [Tc+, Tc-]``, motor side).

The motor torque limits are not part of the Toolbox model. The values used
here (joint side, N.m) are peak joint torques commonly quoted for the
Puma 560; treat them as approximate simulation limits.

The base-to-shoulder height is the Toolbox's 26.45 in = 0.67183 m (the
mounting surface to the shoulder axis), i.e. d1 ~ 0.672 m.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from robot_sim import dynamics, kinematics
from robot_sim.model import SerialModel

INCH_M = 0.0254
"""One inch in metres."""

PEDESTAL_HEIGHT_M = 26.45 * INCH_M
"""Mounting surface to the shoulder axis (Toolbox Puma560 ``base``)."""


def _inertia(ixx: float, iyy: float, izz: float) -> np.ndarray:
    # The Puma model has no products of inertia (Ixy = Iyz = Ixz = 0).
    return np.diag([ixx, iyy, izz])


def puma560_model() -> SerialModel:
    """Build the constant Puma 560 model (SI units, standard DH).

    Returns:
        A :class:`~robot_sim.model.SerialModel` with the named poses qz (zero
        angles, "L" shape), qr (ready, arm up), qs (stretched along x) and
        qn (nominal table-top picking pose, q3 = pi, which lies outside the
        Toolbox's own joint-3 limit of +-135 deg; kept as published).
    """
    deg = math.pi / 180.0
    pi = math.pi
    return SerialModel(
        name="Puma 560",
        a_m=[0.0, 0.4318, 0.0203, 0.0, 0.0, 0.0],
        d_m=[PEDESTAL_HEIGHT_M, 0.0, 0.15005, 0.4318, 0.0, 0.0],
        alpha_rad=[pi / 2, 0.0, -pi / 2, pi / 2, -pi / 2, 0.0],
        qlim_rad=np.array(
            [[-160, 160], [-110, 110], [-135, 135], [-266, 266], [-100, 100], [-266, 266]]
        )
        * deg,
        mass_kg=[0.0, 17.4, 4.8, 0.82, 0.34, 0.09],
        r_com_m=[
            [0.0, 0.0, 0.0],
            [-0.3638, 0.006, 0.2275],
            [-0.0203, -0.0141, 0.070],
            [0.0, 0.019, 0.0],
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 0.032],
        ],
        inertia_com_kgm2=np.stack(
            [
                _inertia(0.0, 0.35, 0.0),
                _inertia(0.13, 0.524, 0.539),
                _inertia(0.066, 0.086, 0.0125),
                _inertia(1.8e-3, 1.3e-3, 1.8e-3),
                _inertia(0.3e-3, 0.4e-3, 0.3e-3),
                _inertia(0.15e-3, 0.15e-3, 0.04e-3),
            ]
        ),
        Jm_kgm2=[200e-6, 200e-6, 200e-6, 33e-6, 33e-6, 33e-6],
        G=[-62.6111, 107.815, -53.7063, 76.0364, 71.923, 76.686],
        B_Nms=[1.48e-3, 0.817e-3, 1.38e-3, 71.2e-6, 82.6e-6, 36.7e-6],
        Tc_pos_Nm=[0.395, 0.126, 0.132, 11.2e-3, 9.26e-3, 3.96e-3],
        Tc_neg_Nm=[-0.435, -0.071, -0.105, -16.9e-3, -14.5e-3, -10.5e-3],
        tau_max_Nm=[97.6, 186.4, 89.4, 24.2, 20.1, 21.3],
        poses={
            "qz": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            "qr": [0.0, pi / 2, -pi / 2, 0.0, 0.0, 0.0],
            "qs": [0.0, 0.0, -pi / 2, 0.0, 0.0, 0.0],
            "qn": [0.0, pi / 4, pi, 0.0, pi / 4, 0.0],
        },
    )


_MODEL = puma560_model()


class _NamedPose:
    """A read-only attribute ``robot.NAME``: the model's pose ``NAME`` (its
    ``poses`` entry, the attribute's own name), as a fresh (n,) array."""

    def __init__(self, doc: str) -> None:
        self.__doc__ = doc

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, robot: Puma560 | None, owner: type | None = None) -> Any:
        return self if robot is None else robot.model.poses[self.name].copy()

    def __set__(self, robot: Puma560, value: object) -> None:
        raise AttributeError(f"{self.name} is the model's pose, not to be set")


class Puma560:
    """Puma 560 facade: the constant model plus the free algorithms.

    Example:
        >>> robot = Puma560()
        >>> T_base_ee = robot.fkine(robot.qz)
        >>> [round(float(x), 4) for x in T_base_ee[:3, 3]]
        [0.4521, -0.15, 1.1036]
    """

    def __init__(self, model: SerialModel | None = None) -> None:
        self.model = model if model is not None else _MODEL

    @property
    def n(self) -> int:
        """Number of joints (6)."""
        return self.model.n

    qz = _NamedPose('Zero joint angles ("L" shape).')
    qr = _NamedPose("Ready pose, arm straight up.")
    qs = _NamedPose("Arm stretched out along x.")
    qn = _NamedPose("Nominal table-top picking pose (q3 = pi, outside the joint-3 limit).")

    def fkine(self, q_rad: Any) -> np.ndarray:
        """T_base_ee, base to the end of link 6 (4, 4), metres."""
        return kinematics.fkine(self.model, q_rad)

    def jacob0(self, q_rad: Any) -> np.ndarray:
        """Geometric Jacobian in the base frame (6, 6), rows [v; omega]."""
        return kinematics.jacob0(self.model, q_rad)

    def ikine(self, T_base_ee: Any) -> list[np.ndarray]:
        """All analytic IK solutions within the joint limits (list of (6,))."""
        return kinematics.ikine_puma(self.model, T_base_ee)

    def rne(self, q_rad: Any, qd_rad_s: Any, qdd_rad_s2: Any) -> np.ndarray:
        """Joint torques (6,) N.m with gravity, armature and friction."""
        return dynamics.rne(self.model, q_rad, qd_rad_s, qdd_rad_s2)

    def inertia(self, q_rad: Any) -> np.ndarray:
        """Joint-space inertia matrix M(q) (6, 6) including armature."""
        return dynamics.inertia(self.model, q_rad)

    def coriolis(self, q_rad: Any, qd_rad_s: Any) -> np.ndarray:
        """Coriolis/centripetal matrix C(q, qd) (6, 6) with C qd = centripetal torques."""
        return dynamics.coriolis(self.model, q_rad, qd_rad_s)

    def gravload(self, q_rad: Any) -> np.ndarray:
        """Gravity load g(q) (6,) N.m: torque holding the arm static."""
        return dynamics.gravload(self.model, q_rad)

    def friction(self, qd_rad_s: Any) -> np.ndarray:
        """Friction torque (6,) that the motors must supply (Toolbox sign)."""
        return dynamics.friction(self.model, qd_rad_s)

    def fdyn(self, q_rad: Any, qd_rad_s: Any, tau_Nm: Any) -> np.ndarray:
        """Forward dynamics qdd = M^-1 (tau - C qd - g - friction) (6,)."""
        return dynamics.forward_dynamics(self.model, q_rad, qd_rad_s, tau_Nm)

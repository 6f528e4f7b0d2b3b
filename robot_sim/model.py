"""Constant model of a serial revolute manipulator in standard DH form.

Pinocchio style: a :class:`SerialModel` is immutable data (its arrays are
read-only); algorithms are free functions in :mod:`robot_sim.kinematics` and
:mod:`robot_sim.dynamics` that take the model as first argument. All
quantities are SI with the unit in the name.

Conventions follow Corke, *Robotics, Vision and Control* (2nd ed., 2017),
section 7.1 (standard Denavit-Hartenberg, link i moves with joint i) and the
Robotics Toolbox ``Link`` dynamic parameters: inertia about the centre of
mass expressed in the link frame, motor-side friction and armature.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, TypeVar, cast

import numpy as np

from robot_sim.errors import RobotSimError

T = TypeVar("T")

GRAVITY_M_S2 = np.array([0.0, 0.0, -9.81])
"""Gravity vector in the base frame (z up), as in the Robotics Toolbox."""


def _frozen(name: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.array(value, dtype=float)
    if arr.shape != shape:
        raise RobotSimError(name, f"expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise RobotSimError(name, "contains a non-finite value")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class SerialModel:
    """Kinematic and dynamic parameters of an n-joint revolute arm.

    Attributes:
        name: Human-readable robot name.
        a_m: DH link lengths a_i (n,).
        d_m: DH link offsets d_i (n,).
        alpha_rad: DH link twists alpha_i (n,).
        qlim_rad: Joint limits, rows [min, max] (n, 2).
        mass_kg: Link masses (n,).
        r_com_m: Centre of mass of link i in frame i (n, 3).
        inertia_com_kgm2: Inertia tensor of link i about its centre of mass,
            in frame i (n, 3, 3).
        Jm_kgm2: Motor armature inertia, motor side (n,).
        G: Gear ratio (motor turns per joint turn; sign gives direction) (n,).
        B_Nms: Motor viscous friction, motor side (n,).
        Tc_pos_Nm: Motor Coulomb friction for positive joint velocity (n,).
        Tc_neg_Nm: Motor Coulomb friction for negative joint velocity (n,),
            negative numbers as in the Toolbox ``Tc = [Tc+, Tc-]``.
        tau_max_Nm: Joint-side motor torque limit magnitude (n,).
        gravity_m_s2: Gravity vector in the base frame (3,).
        poses: Named joint configurations (read-only mapping to (n,) arrays).
    """

    name: str
    a_m: np.ndarray
    d_m: np.ndarray
    alpha_rad: np.ndarray
    qlim_rad: np.ndarray
    mass_kg: np.ndarray
    r_com_m: np.ndarray
    inertia_com_kgm2: np.ndarray
    Jm_kgm2: np.ndarray
    G: np.ndarray
    B_Nms: np.ndarray
    Tc_pos_Nm: np.ndarray
    Tc_neg_Nm: np.ndarray
    tau_max_Nm: np.ndarray
    gravity_m_s2: np.ndarray = field(default_factory=lambda: GRAVITY_M_S2.copy())
    poses: Any = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = int(np.asarray(self.a_m).shape[0])
        vec = (n,)
        for name in (
            "a_m",
            "d_m",
            "alpha_rad",
            "mass_kg",
            "Jm_kgm2",
            "G",
            "B_Nms",
            "Tc_pos_Nm",
            "Tc_neg_Nm",
            "tau_max_Nm",
        ):
            object.__setattr__(self, name, _frozen(name, getattr(self, name), vec))
        object.__setattr__(self, "qlim_rad", _frozen("qlim_rad", self.qlim_rad, (n, 2)))
        object.__setattr__(self, "r_com_m", _frozen("r_com_m", self.r_com_m, (n, 3)))
        object.__setattr__(
            self,
            "inertia_com_kgm2",
            _frozen("inertia_com_kgm2", self.inertia_com_kgm2, (n, 3, 3)),
        )
        object.__setattr__(self, "gravity_m_s2", _frozen("gravity_m_s2", self.gravity_m_s2, (3,)))
        if np.any(self.qlim_rad[:, 0] >= self.qlim_rad[:, 1]):
            raise RobotSimError("qlim_rad", "each row must be [min, max] with min < max")
        if np.any(self.mass_kg < 0):
            raise RobotSimError("mass_kg", "masses must be non-negative")
        if np.any(self.tau_max_Nm <= 0):
            raise RobotSimError("tau_max_Nm", "torque limits must be positive")
        poses = {k: _frozen(f"poses[{k!r}]", v, vec) for k, v in dict(self.poses).items()}
        object.__setattr__(self, "poses", MappingProxyType(poses))
        object.__setattr__(self, "_derived", {})

    def derived(self, key: str, factory: Callable[[SerialModel], T]) -> T:
        """Constants derived from this (immutable) model, computed once per key.

        Algorithms use this for per-model precomputation (trigonometric DH
        constants, square roots of inertias, reflected friction) so that the
        1 kHz loop does not redo it.

        Args:
            key: Name of the derived quantity.
            factory: Computes it from the model on first use.
        """
        cache: dict[str, object] = self._derived  # type: ignore[attr-defined]
        if key not in cache:
            cache[key] = factory(self)
        return cast(T, cache[key])  # one factory per key: the value is the factory's type

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.a_m.shape[0])

    @property
    def armature_kgm2(self) -> np.ndarray:
        """Motor inertia reflected to the joint, G^2 Jm (Corke 2017, eq. 9.8)."""
        return self.G**2 * self.Jm_kgm2

    def check_q(self, q_rad: Any, name: str = "q_rad") -> np.ndarray:
        """Return ``q_rad`` as a finite float array of shape (n,) or raise.

        Args:
            q_rad: Joint vector.
            name: Element name used in the error message.

        Raises:
            RobotSimError: Wrong shape or non-finite entries.
        """
        q = np.asarray(q_rad, dtype=float)
        if q.shape != (self.n,):
            raise RobotSimError(name, f"expected {self.n} joint values, got shape {q.shape}")
        if not np.all(np.isfinite(q)):
            raise RobotSimError(name, "contains a non-finite value")
        return q

    def within_limits(self, q_rad: np.ndarray, tol_rad: float = 1e-9) -> bool:
        """True when every joint lies inside its limits (inclusive, with tolerance)."""
        q = np.asarray(q_rad, dtype=float)
        return bool(
            np.all(q >= self.qlim_rad[:, 0] - tol_rad)
            and np.all(q <= self.qlim_rad[:, 1] + tol_rad)
        )

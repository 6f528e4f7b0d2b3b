"""Simulated vision: locate an object by averaging noisy camera pictures.

This is exactly the paper's example of alternative primitive actions with a
cost/reliability trade-off (section III, around eq. 5): "to improve the
reliability of locating a point within a noisy image with a given accuracy,
one has to average several pictures of the image. If the cost is defined as
the number of required pictures ... the reliability will depend on the
number of images (i.e., the cost) used to compute the average."

Model: each picture measures the object's (x, y) position on the table with
independent Gaussian noise of standard deviation sigma per axis. Averaging
n pictures gives an estimate with per-axis deviation sigma / sqrt(n); the
radial error then follows a Rayleigh law, so an algorithm succeeding when
the error is within ``tolerance_m`` has the closed-form reliability

``R(n) = 1 - exp(-n tol^2 / (2 sigma^2))``,

increasing in n, while its cost grows linearly with n.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robot_sim.errors import RobotSimError


def expected_reliability(n_pictures: int, sigma_m: float, tolerance_m: float) -> float:
    """Closed-form success probability of averaging n pictures (Rayleigh CDF).

    Args:
        n_pictures: Pictures averaged.
        sigma_m: Per-axis noise of one picture.
        tolerance_m: Success radius.

    Returns:
        ``1 - exp(-n tol^2 / (2 sigma^2))``.
    """
    if n_pictures < 1 or sigma_m <= 0 or tolerance_m <= 0:
        raise RobotSimError("expected_reliability", "needs n >= 1 and positive sigma, tolerance")
    return 1.0 - math.exp(-n_pictures * tolerance_m**2 / (2.0 * sigma_m**2))


class Camera:
    """A noisy overhead camera with a "blind" fault switch.

    Args:
        sigma_m: Per-axis position noise of one picture.
        seed: Seed of the camera's random generator (deterministic runs).
        time_per_picture_s: Acquisition time of one picture.
    """

    def __init__(self, sigma_m: float = 0.004, seed: int = 0, time_per_picture_s: float = 0.04):
        if not (sigma_m > 0 and math.isfinite(sigma_m)):
            raise RobotSimError("camera.sigma_m", "must be a positive finite deviation")
        if time_per_picture_s < 0:
            raise RobotSimError("camera.time_per_picture_s", "must be non-negative")
        self.sigma_m = float(sigma_m)
        self.time_per_picture_s = float(time_per_picture_s)
        self.rng = np.random.default_rng(seed)
        self.blind = False
        self.pictures_taken = 0

    def picture(self, true_xy_m: np.ndarray) -> np.ndarray | None:
        """One noisy (x, y) measurement, or None while the camera is blind."""
        self.pictures_taken += 1
        if self.blind:
            return None
        return np.asarray(true_xy_m, dtype=float)[:2] + self.rng.normal(0.0, self.sigma_m, 2)


@dataclass(frozen=True)
class LocateResult:
    """Outcome of one locate-object run.

    Attributes:
        success: Estimate within tolerance of the true position.
        estimate_xy_m: Averaged estimate (None when the camera was blind).
        error_m: Distance from the true position (inf when blind).
        cost: Pictures used (the paper's cost measure).
        duration_s: Acquisition time.
        reason: "ok", "out of tolerance" or "camera blind".
    """

    success: bool
    estimate_xy_m: np.ndarray | None
    error_m: float
    cost: float
    duration_s: float
    reason: str


@dataclass(frozen=True)
class LocateAlgorithm:
    """Locate-object primitive action: average ``n_pictures`` pictures.

    Attributes:
        name: Action name (e.g. "locate_avg4").
        n_pictures: Pictures averaged (cost grows, reliability grows).
        tolerance_m: Success radius.
        cost_per_picture: Cost units per picture.
    """

    name: str
    n_pictures: int
    tolerance_m: float = 0.003
    cost_per_picture: float = 1.0

    def __post_init__(self) -> None:
        if self.n_pictures < 1:
            raise RobotSimError(f"algorithm {self.name!r} n_pictures", "must be at least 1")
        if not self.tolerance_m > 0:
            raise RobotSimError(f"algorithm {self.name!r} tolerance_m", "must be positive")

    @property
    def cost(self) -> float:
        """Cost of one run."""
        return self.n_pictures * self.cost_per_picture

    def reliability(self, camera: Camera) -> float:
        """Closed-form reliability with this camera (see module docstring)."""
        return expected_reliability(self.n_pictures, camera.sigma_m, self.tolerance_m)

    def locate(self, camera: Camera, true_xy_m: np.ndarray) -> LocateResult:
        """Run the algorithm against the true object position."""
        duration = self.n_pictures * camera.time_per_picture_s
        pics = [camera.picture(true_xy_m) for _ in range(self.n_pictures)]
        if any(p is None for p in pics):
            return LocateResult(False, None, math.inf, self.cost, duration, "camera blind")
        est = np.mean(np.stack(pics), axis=0)
        err = float(np.linalg.norm(est - np.asarray(true_xy_m, dtype=float)[:2]))
        ok = err <= self.tolerance_m
        return LocateResult(ok, est, err, self.cost, duration, "ok" if ok else "out of tolerance")


def standard_algorithms(tolerance_m: float = 0.003) -> tuple[LocateAlgorithm, ...]:
    """Three alternatives averaging 1, 4 and 16 pictures."""
    return tuple(LocateAlgorithm(f"locate_avg{n}", n, tolerance_m=tolerance_m) for n in (1, 4, 16))

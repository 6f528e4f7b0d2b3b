"""Simulated vision: reliability of averaging n pictures (the paper's example)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from robot_sim import Camera, LocateAlgorithm, RobotSimError, expected_reliability
from robot_sim.vision import standard_algorithms

TRUE_XY = np.array([0.55, -0.10])
TRIALS = 2000


def _success_rate(algo: LocateAlgorithm, seed: int) -> float:
    cam = Camera(sigma_m=0.004, seed=seed)
    return sum(algo.locate(cam, TRUE_XY).success for _ in range(TRIALS)) / TRIALS


@pytest.mark.parametrize("n", [1, 2, 4, 8, 16])
def test_success_rate_matches_the_rayleigh_closed_form(n: int) -> None:
    algo = LocateAlgorithm(f"avg{n}", n, tolerance_m=0.003)
    p = expected_reliability(n, 0.004, 0.003)
    rate = _success_rate(algo, seed=100 + n)
    # Binomial bound: 4.5 standard deviations (two-sided miss chance < 1e-5).
    sd = math.sqrt(p * (1 - p) / TRIALS)
    assert abs(rate - p) <= 4.5 * sd + 1e-12


def test_reliability_and_cost_grow_with_averaging() -> None:
    algos = standard_algorithms(tolerance_m=0.003)
    rates = [_success_rate(a, seed=7) for a in algos]
    costs = [a.cost for a in algos]
    cam = Camera(sigma_m=0.004)
    closed = [a.reliability(cam) for a in algos]
    assert costs == sorted(costs) and len(set(costs)) == 3
    assert closed == sorted(closed)
    # Each step up is significant against the binomial noise of both rates.
    for lo, hi in itertools.pairwise(rates):
        sd = math.sqrt((lo * (1 - lo) + hi * (1 - hi)) / TRIALS)
        assert hi - lo > 4 * sd


def test_closed_form_hand_values() -> None:
    # tol = sigma: R(1) = 1 - e^-0.5, R(4) = 1 - e^-2.
    assert expected_reliability(1, 1.0, 1.0) == pytest.approx(1 - math.exp(-0.5))
    assert expected_reliability(4, 1.0, 1.0) == pytest.approx(1 - math.exp(-2.0))


def test_seeded_camera_is_deterministic() -> None:
    np.testing.assert_array_equal(Camera(seed=5).picture(TRUE_XY), Camera(seed=5).picture(TRUE_XY))
    algo = LocateAlgorithm("avg4", 4)
    r1 = algo.locate(Camera(seed=9), TRUE_XY)
    r2 = algo.locate(Camera(seed=9), TRUE_XY)
    np.testing.assert_array_equal(r1.estimate_xy_m, r2.estimate_xy_m)
    assert (r1.success, r1.error_m, r1.cost) == (r2.success, r2.error_m, r2.cost)
    assert not np.array_equal(r1.estimate_xy_m, algo.locate(Camera(seed=10), TRUE_XY).estimate_xy_m)


def test_blind_camera_fault_fails_every_locate() -> None:
    cam = Camera(seed=1)
    cam.blind = True
    for algo in standard_algorithms():
        res = algo.locate(cam, TRUE_XY)
        assert not res.success
        assert res.reason == "camera blind"
        assert res.estimate_xy_m is None
        assert res.cost == algo.cost
    cam.blind = False
    assert LocateAlgorithm("avg16", 16, tolerance_m=0.01).locate(cam, TRUE_XY).success


def test_bad_vision_inputs() -> None:
    with pytest.raises(RobotSimError, match="sigma_m"):
        Camera(sigma_m=0.0)
    with pytest.raises(RobotSimError, match="n_pictures"):
        LocateAlgorithm("none", 0)
    with pytest.raises(RobotSimError, match="expected_reliability"):
        expected_reliability(0, 1.0, 1.0)

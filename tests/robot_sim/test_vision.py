"""Simulated vision: reliability of averaging n pictures (the paper's example)."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest

from robot_sim import Camera, LocateAlgorithm, RobotSimError, expected_reliability
from robot_sim.driver import DEMO_LAYOUT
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


# -- the Puma demo's camera against the demo net's declared reliabilities ----

DEMO_TRIALS = 20000


def _demo_figures() -> dict[str, tuple[int, float]]:
    """locate action -> (pictures, declared reliability) of the demo net."""
    net = Path(__file__).resolve().parents[2] / "nets/examples/puma_pick_and_place.json"
    doc = json.loads(net.read_text(encoding="utf-8"))
    (task,) = [t for t in doc["interpretation"]["primitive_tasks"] if t["place"] == "locate"]
    return {a["name"]: (a["parameters"]["pictures"], a["reliability"]) for a in task["actions"]}


def test_demo_camera_monte_carlo_matches_the_closed_form_and_the_net() -> None:
    """The driver's camera (DEMO_LAYOUT: sigma 2.374 mm, tolerance 3 mm) run
    through the same Camera/LocateAlgorithm code the driver uses: its success
    rate per picture count matches the Rayleigh closed form, and the demo
    net's declared reliabilities are that closed form within 0.0015 (0.55,
    0.96 and, for 16 pictures, 1 - exp(-12.78) = 0.999997)."""
    sigma, tol = DEMO_LAYOUT.camera_sigma_m, DEMO_LAYOUT.locate_tolerance_m
    declared = _demo_figures()
    assert sorted(n for n, _ in declared.values()) == [1, 4, 16]
    for name, (n, r_net) in declared.items():
        algo = LocateAlgorithm(name, n, tolerance_m=tol)
        cam = Camera(sigma_m=sigma, seed=1000 + n)
        rate = sum(algo.locate(cam, TRUE_XY).success for _ in range(DEMO_TRIALS)) / DEMO_TRIALS
        p = expected_reliability(n, sigma, tol)
        sd = math.sqrt(p * (1 - p) / DEMO_TRIALS)
        # 4.5 binomial deviations, plus one trial for the nearly sure 16 pictures.
        assert abs(rate - p) <= 4.5 * sd + 1.0 / DEMO_TRIALS, (name, rate, p)
        assert abs(r_net - p) <= 0.0015, (name, r_net, p)
    closed = {name: expected_reliability(n, sigma, tol) for name, (n, _) in declared.items()}
    assert closed["locate_avg1"] == pytest.approx(0.55, abs=5e-4)
    assert closed["locate_avg4"] == pytest.approx(0.959, abs=5e-4)
    assert closed["locate_avg16"] > 0.99999


def test_demo_optimum_is_the_same_under_declared_and_simulated_reliabilities() -> None:
    """J = 1 - R + rho C (eq. 5) with rho = 1 / max C = 1/16 (III.A): the
    declared and the simulated R pick the same optimum, locate_avg4, with J
    0.29 against 0.51 (avg1) and 1.0 (avg16)."""
    declared = _demo_figures()
    rho = 1.0 / max(n for n, _ in declared.values())  # cost = pictures
    sim = {
        name: 1
        - expected_reliability(n, DEMO_LAYOUT.camera_sigma_m, DEMO_LAYOUT.locate_tolerance_m)
        + rho * n
        for name, (n, _) in declared.items()
    }
    net = {name: 1 - r + rho * n for name, (n, r) in declared.items()}
    assert min(sim, key=sim.__getitem__) == min(net, key=net.__getitem__) == "locate_avg4"
    assert sim["locate_avg4"] == pytest.approx(0.2910, abs=1e-4)
    assert sim["locate_avg1"] == pytest.approx(0.5125, abs=1e-4)
    assert sim["locate_avg16"] == pytest.approx(1.0, abs=1e-5)

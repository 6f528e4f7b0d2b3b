"""The compiled kernel against the numpy reference: terms, RNE, plant trajectories.

The numpy implementation (:mod:`robot_sim.dynamics`, itself tested against
an independent link-frame recursion in test_dynamics.py) is the reference;
the kernel uses different algorithms (composite-rigid-body M, base-frame
Newton-Euler bias, its own Cholesky), so agreement to round-off is a real
check. Besides the Puma, a random 7-joint arm with full inertia tensors,
a heavy first link and tilted gravity exercises what the Puma's diagonal
inertias and m1 = 0 would not.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from robot_sim import (
    JointControllers,
    Plant,
    RobotSimError,
    SerialModel,
    Simulation,
    default_gains,
    dynamics_terms,
    puma560_model,
    rne,
)
from robot_sim.dynamics_fast import _solve_lu, _solve_spd, dynamics_terms_fast, rne_fast

PUMA = puma560_model()
ROOT = Path(__file__).resolve().parents[2]
TOL = {"rtol": 1e-10, "atol": 1e-10}


def _random_arm(seed: int, n: int = 7) -> SerialModel:
    rng = np.random.default_rng(seed)
    inertias = []
    for _ in range(n):
        A = rng.normal(size=(3, 3)) * 0.3
        inertias.append(A @ A.T + 0.01 * np.eye(3))  # full, with products of inertia
    G = rng.uniform(20, 100, n) * rng.choice([-1, 1], n)
    return SerialModel(
        name="random arm",
        a_m=rng.uniform(0, 0.5, n),
        d_m=rng.uniform(-0.3, 0.3, n),
        alpha_rad=rng.choice([-np.pi / 2, 0.0, np.pi / 2, 0.3], n),
        qlim_rad=np.tile([-2.5, 2.5], (n, 1)),
        mass_kg=rng.uniform(0.5, 20, n),
        r_com_m=rng.uniform(-0.2, 0.2, (n, 3)),
        inertia_com_kgm2=np.stack(inertias),
        Jm_kgm2=rng.uniform(1e-5, 3e-4, n),
        G=G,
        B_Nms=rng.uniform(1e-5, 2e-3, n),
        Tc_pos_Nm=rng.uniform(0.001, 0.4, n),
        Tc_neg_Nm=-rng.uniform(0.001, 0.4, n),
        tau_max_Nm=rng.uniform(50, 200, n),
        gravity_m_s2=[0.8, -1.1, -9.7],
    )


MODELS = [PUMA, _random_arm(1), _random_arm(2, n=4)]


def _states(model: SerialModel, k: int, seed: int) -> list[tuple[np.ndarray, ...]]:
    rng = np.random.default_rng(seed)
    n = model.n
    return [
        (rng.uniform(-np.pi, np.pi, n), rng.uniform(-4, 4, n), rng.uniform(-10, 10, n))
        for _ in range(k)
    ]


@pytest.mark.parametrize("model", MODELS, ids=lambda m: f"{m.name}-{m.n}")
def test_terms_equal_the_reference_on_random_states(model: SerialModel) -> None:
    for q, qd, _ in _states(model, 40, seed=7):
        for gravity in (True, False):
            ref = dynamics_terms(model, q, qd, gravity=gravity)
            fast = dynamics_terms_fast(model, q, qd, gravity=gravity)
            np.testing.assert_allclose(fast.M, ref.M, **TOL)
            np.testing.assert_allclose(fast.c, ref.c, **TOL)
            np.testing.assert_allclose(fast.g, ref.g, **TOL)
    # The comparison is not vacuous: the bias and gravity really are large.
    assert np.max(np.abs(ref.c)) > 1.0 and np.max(np.abs(fast.g)) == 0.0


@pytest.mark.parametrize("model", MODELS, ids=lambda m: f"{m.name}-{m.n}")
def test_rne_equals_the_reference_with_every_option(model: SerialModel) -> None:
    options = [
        {},
        {"coulomb_smoothing_rad_s": 0.01},
        {"gravity": False, "motor": False},
        {"with_friction": False},
        {"motor": False, "coulomb_smoothing_rad_s": 0.5},
    ]
    for q, qd, qdd in _states(model, 20, seed=11):
        qd[0] = 0.0  # the discontinuous sign at rest
        for opts in options:
            np.testing.assert_allclose(
                rne_fast(model, q, qd, qdd, **opts), rne(model, q, qd, qdd, **opts), **TOL
            )


@pytest.mark.parametrize("model", MODELS, ids=lambda m: f"{m.name}-{m.n}")
def test_crba_inertia_equals_newton_euler_columns(model: SerialModel) -> None:
    # Inside the kernel, two algorithms: M(q) by composite bodies equals the
    # Newton-Euler torques for unit accelerations (M e_j, armature included).
    n = model.n
    for q, _, _ in _states(model, 10, seed=3):
        M = dynamics_terms_fast(model, q, np.zeros(n)).M
        cols = [
            rne_fast(model, q, np.zeros(n), e, gravity=False, with_friction=False)
            for e in np.eye(n)
        ]
        np.testing.assert_allclose(M, np.stack(cols, axis=1), **TOL)
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-14)
        assert np.all(np.linalg.eigvalsh(M) > 0)


def test_linear_solvers_equal_numpy_and_cholesky_refuses_indefinite() -> None:
    rng = np.random.default_rng(13)
    for m in (1, 3, 6):
        A = rng.normal(size=(m, m))
        b = rng.normal(size=m)
        spd = A @ A.T + m * np.eye(m)
        x = np.zeros(m)
        assert _solve_spd(spd, b, x)
        np.testing.assert_allclose(x, np.linalg.solve(spd, b), rtol=1e-12, atol=1e-12)
        # The fallback path: with a zero (m > 1) or negative first pivot the
        # matrix is not positive definite; LU with pivoting solves it.
        indef = spd.copy()
        indef[0, 0] = 0.0 if m > 1 else -2.0
        x[:] = 7.0
        assert not _solve_spd(indef, b, x)
        assert np.all(x == 7.0)  # untouched on refusal
        _solve_lu(indef, b, x)
        np.testing.assert_allclose(x, np.linalg.solve(indef, b), rtol=1e-10, atol=1e-12)


def _plant_pair(**kw: object) -> tuple[Plant, Plant]:
    return Plant(PUMA, fast_dynamics=True, **kw), Plant(PUMA, fast_dynamics=False, **kw)


def _drive(plants: tuple[Plant, Plant], taus: np.ndarray, *, with_terms: bool) -> float:
    # Apply the same torque sequence to both plants; largest state difference.
    worst = 0.0
    for tau in taus:
        for p in plants:
            p.advance(tau, 1e-3, p.terms() if with_terms else None)
        fast, ref = plants
        worst = max(
            worst,
            float(np.max(np.abs(fast.q_rad - ref.q_rad))),
            float(np.max(np.abs(fast.qd_rad_s - ref.qd_rad_s))),
        )
        np.testing.assert_array_equal(fast.last_tau_Nm, ref.last_tau_Nm)
    return worst


@pytest.mark.parametrize(
    ("kw", "with_terms"),
    [
        ({"integrator": "semi_implicit"}, True),
        ({"integrator": "semi_implicit", "n_substeps": 3}, False),
        ({"integrator": "rk4", "n_substeps": 2}, True),
        ({"integrator": "rk4", "with_friction": False, "gravity": False}, False),
    ],
)
def test_plant_trajectories_agree_with_the_reference(kw: dict, with_terms: bool) -> None:
    rng = np.random.default_rng(5)
    q0 = np.array([0.3, 0.5, -0.4, 0.6, 0.8, -0.3])
    plants = _plant_pair(q_rad=q0, qd_rad_s=[0.5, -0.3, 0.2, 1.0, -1.0, 0.5], **kw)
    # Random torques well inside the limits, changing every 20 ms.
    taus = np.repeat(rng.uniform(-0.3, 0.3, (15, 6)) * PUMA.tau_max_Nm, 20, axis=0)
    assert _drive(plants, taus, with_terms=with_terms) < 1e-9
    assert np.max(np.abs(plants[0].q_rad - q0)) > 0.05  # the arm really moved


def test_faults_agree_stall_saturation_and_joint_stops() -> None:
    plants = _plant_pair(q_rad=PUMA.poses["qz"])
    for p in plants:
        p.stall_joint(1)
    # Joint 3 saturates and runs into its stop; joint 2 is stalled.
    tau = np.zeros(6)
    tau[2] = 2.0 * PUMA.tau_max_Nm[2]
    tau[0] = 0.3 * PUMA.tau_max_Nm[0]
    assert _drive(plants, np.tile(tau, (600, 1)), with_terms=True) < 1e-9
    for p in plants:
        p.stall_joint(1, False)
    assert _drive(plants, np.tile(-tau, (200, 1)), with_terms=False) < 1e-9
    fast, ref = plants
    for name in ("joint_limit", "torque_saturated", "stalled"):
        np.testing.assert_array_equal(getattr(fast.faults, name), getattr(ref.faults, name))
    assert fast.faults.joint_limit[2] and fast.faults.torque_saturated[2]
    assert not fast.faults.joint_limit[1]


def test_simulation_uses_the_kernel_by_default_and_matches_the_reference() -> None:
    sims = []
    for fast in (True, False):
        sim = Simulation(PUMA, fast_dynamics=fast)
        sim.move_joints(PUMA.poses["qr"], 1.0)
        sim.move_joints([0.5, 0.2, -1.0, 0.4, 0.6, -0.2], 0.8)
        sim.step(2000)
        sims.append(sim)
    live = Simulation(PUMA).plant
    assert live.dynamics_kernel == "numba"
    live.fast_dynamics = False  # settings are read per period
    assert live.dynamics_kernel == "numpy"
    assert [s.plant.dynamics_kernel for s in sims] == ["numba", "numpy"]
    np.testing.assert_allclose(sims[0].q_rad, sims[1].q_rad, rtol=0, atol=1e-10)
    np.testing.assert_allclose(sims[0].qd_rad_s, sims[1].qd_rad_s, rtol=0, atol=1e-9)
    assert np.max(np.abs(sims[0].q_rad - PUMA.poses["qz"])) > 0.5


def test_bad_inputs_name_the_element() -> None:
    plant = Plant(PUMA, PUMA.poses["qz"])
    with pytest.raises(RobotSimError, match="tau_cmd_Nm"):
        plant.advance(np.zeros(5), 1e-3)
    with pytest.raises(RobotSimError, match="qdd_rad_s2"):
        rne_fast(PUMA, np.zeros(6), np.zeros(6), np.zeros(7))
    with pytest.raises(RobotSimError, match="smoothing"):
        rne_fast(PUMA, np.zeros(6), np.zeros(6), np.zeros(6), coulomb_smoothing_rad_s=0.0)
    gains = default_gains(PUMA)
    with pytest.raises(RobotSimError, match="fast_dynamics"):
        Simulation(
            PUMA,
            plant=Plant(PUMA, PUMA.poses["qz"], fast_dynamics=False),
            controllers=JointControllers(PUMA, gains),
            fast_dynamics=True,
        )


@pytest.mark.slow
def test_kernel_works_without_a_writable_cache(tmp_path: Path) -> None:
    # No cache location usable (the only locator allowed points below a
    # regular file): numba cannot cache, the kernels compile in memory and
    # still agree with the reference, with warnings as errors.
    blocker = tmp_path / "not_a_dir"
    blocker.write_text("")
    script = textwrap.dedent(
        """
        import numpy as np
        from robot_sim import dynamics_fast, dynamics_terms, puma560_model
        from numba.core.caching import NullCache
        assert isinstance(dynamics_fast.advance_kernel._cache, NullCache)
        m = puma560_model()
        q = np.array([0.1, 0.7, -1.2, 0.4, 0.9, -0.5]); qd = np.linspace(-1, 1, 6)
        a, b = dynamics_terms(m, q, qd), dynamics_fast.dynamics_terms_fast(m, q, qd)
        assert np.allclose(a.M, b.M, rtol=1e-10, atol=1e-10)
        assert np.allclose(a.c + a.g, b.c + b.g, rtol=1e-10, atol=1e-10)
        print("ok")
        """
    )
    env = dict(os.environ)
    env["NUMBA_CACHE_DIR"] = str(blocker / "cache")
    env["NUMBA_CACHE_LOCATOR_CLASSES"] = "UserProvidedCacheLocator"
    env["PYTHONPATH"] = str(ROOT)
    out = subprocess.run(
        [sys.executable, "-W", "error", "-c", script],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"

"""Inverse and forward dynamics of the Puma 560 against independent methods."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_sim import (
    Plant,
    Puma560,
    RobotSimError,
    coriolis,
    dynamics_terms,
    forward_dynamics,
    friction,
    gravload,
    inertia,
    kinetic_energy,
    potential_energy,
    rne,
)

ROBOT = Puma560()
MODEL = ROBOT.model
G0 = 9.81


def _lwp_rne(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, grav: float = G0) -> np.ndarray:
    """Independent rigid-body RNE in link frames (Luh, Walker and Paul 1980).

    The classic standard-DH recursion (Fu, Gonzalez and Lee, *Robotics*, 1987,
    section 3.3): velocities and forces expressed in each link's own frame,
    one Python loop per link, no batching.
    """
    n = 6
    z0 = np.array([0.0, 0.0, 1.0])
    Rs, ps = [], []
    for i in range(n):
        ct, st = math.cos(q[i]), math.sin(q[i])
        ca, sa = math.cos(MODEL.alpha_rad[i]), math.sin(MODEL.alpha_rad[i])
        Rs.append(np.array([[ct, -st * ca, st * sa], [st, ct * ca, -ct * sa], [0, sa, ca]]))
        ps.append(np.array([MODEL.a_m[i], MODEL.d_m[i] * sa, MODEL.d_m[i] * ca]))
    w = np.zeros(3)
    wd = np.zeros(3)
    vd = np.array([0.0, 0.0, grav])  # base acceleration -g
    (
        Fs,
        Ns,
    ) = [], []
    for i in range(n):
        Rt = Rs[i].T
        wd = Rt @ (wd + z0 * qdd[i] + np.cross(w, z0 * qd[i]))
        w = Rt @ (w + z0 * qd[i])
        vd = np.cross(wd, ps[i]) + np.cross(w, np.cross(w, ps[i])) + Rt @ vd
        r = MODEL.r_com_m[i]
        vc = np.cross(wd, r) + np.cross(w, np.cross(w, r)) + vd
        Ic = MODEL.inertia_com_kgm2[i]
        Fs.append(MODEL.mass_kg[i] * vc)
        Ns.append(Ic @ wd + np.cross(w, Ic @ w))
    tau = np.zeros(n)
    f = np.zeros(3)
    nn = np.zeros(3)
    for i in reversed(range(n)):
        R = np.eye(3) if i == n - 1 else Rs[i + 1]
        nn = R @ (nn + np.cross(R.T @ ps[i], f)) + np.cross(ps[i] + MODEL.r_com_m[i], Fs[i]) + Ns[i]
        f = R @ f + Fs[i]
        tau[i] = nn @ (Rs[i].T @ z0)
    return tau


STATES = [np.random.default_rng(s).uniform(-2, 2, (3, 6)) for s in range(5)]


@pytest.mark.parametrize("state", STATES, ids=[f"s{i}" for i in range(len(STATES))])
def test_rne_matches_link_frame_recursion(state: np.ndarray) -> None:
    q, qd, qdd = state
    tau = rne(MODEL, q, qd, qdd, motor=False, with_friction=False)
    np.testing.assert_allclose(tau, _lwp_rne(q, qd, qdd), atol=1e-10)


def test_rne_adds_armature_and_toolbox_friction() -> None:
    q, qd, qdd = STATES[0]
    rigid = _lwp_rne(q, qd, qdd)
    G = MODEL.G
    # Toolbox Link.friction returns -|G|(B|G|qd + Tc); rne subtracts it.
    tc = np.where(qd > 0, MODEL.Tc_pos_Nm, MODEL.Tc_neg_Nm)
    expected = rigid + G**2 * MODEL.Jm_kgm2 * qdd + np.abs(G) * (MODEL.B_Nms * np.abs(G) * qd + tc)
    np.testing.assert_allclose(ROBOT.rne(q, qd, qdd), expected, atol=1e-10)


def test_friction_hand_values_for_joint_1() -> None:
    # |G1| = 62.6111, B1 = 1.48e-3, Tc1 = [0.395, -0.435] at the motor.
    f_pos = friction(MODEL, np.array([1.0, 0, 0, 0, 0, 0]))[0]
    f_neg = friction(MODEL, np.array([-1.0, 0, 0, 0, 0, 0]))[0]
    assert f_pos == pytest.approx(62.6111**2 * 1.48e-3 + 62.6111 * 0.395, rel=1e-12)
    assert f_neg == pytest.approx(-(62.6111**2) * 1.48e-3 - 62.6111 * 0.435, rel=1e-12)
    assert friction(MODEL, np.zeros(6)) == pytest.approx(np.zeros(6))
    # The smoothed sign tends to the Toolbox value far from rest.
    sm = friction(MODEL, np.array([1.0, -1, 1, -1, 1, -1]), smoothing_rad_s=0.01)
    np.testing.assert_allclose(sm, friction(MODEL, np.array([1.0, -1, 1, -1, 1, -1])), rtol=1e-12)


def test_gravity_at_qz_from_static_lever_arms() -> None:
    # At qz the shoulder axis is horizontal (-y) at x = 0 and the elbow axis
    # at x = a2. Centres of mass (x, from the DH geometry): link 2 at
    # a2 + r2x = 0.068, link 3 at a2 + a3 + r3x = a2, links 4-6 at a2 + a3.
    a2, a3 = 0.4318, 0.0203
    m = MODEL.mass_kg
    tau2 = G0 * (m[1] * (a2 - 0.3638) + m[2] * a2 + (m[3] + m[4] + m[5]) * (a2 + a3))
    tau3 = G0 * (m[2] * 0.0 + (m[3] + m[4] + m[5]) * a3)
    expected = np.array([0.0, tau2, tau3, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(gravload(MODEL, ROBOT.qz), expected, atol=1e-10)
    # The value printed by the Robotics Toolbox (Corke, RVC, gravload(qz)).
    np.testing.assert_allclose(gravload(MODEL, ROBOT.qz)[1:3], [37.4837, 0.2489], atol=1e-4)


@pytest.mark.parametrize("seed", range(3))
def test_gravity_is_the_gradient_of_potential_energy(seed: int) -> None:
    q = np.random.default_rng(40 + seed).uniform(-2, 2, 6)
    h = 1e-6
    grad = np.array(
        [
            (potential_energy(MODEL, q + h * e) - potential_energy(MODEL, q - h * e)) / (2 * h)
            for e in np.eye(6)
        ]
    )
    np.testing.assert_allclose(gravload(MODEL, q), grad, atol=1e-6)


@pytest.mark.parametrize("state", STATES, ids=[f"s{i}" for i in range(len(STATES))])
def test_inertia_symmetric_positive_definite_and_equal_to_rne_columns(state: np.ndarray) -> None:
    q = state[0]
    M = inertia(MODEL, q)
    np.testing.assert_allclose(M, M.T, atol=1e-14)
    assert np.linalg.eigvalsh(M).min() > 0.1  # armature alone gives >= G^2 Jm ~ 0.17
    cols = np.stack([_lwp_rne(q, np.zeros(6), e, grav=0.0) for e in np.eye(6)], axis=1)
    np.testing.assert_allclose(M, cols + np.diag(MODEL.armature_kgm2), atol=1e-10)


@pytest.mark.parametrize("state", STATES, ids=[f"s{i}" for i in range(len(STATES))])
def test_terms_reassemble_rne_and_coriolis(state: np.ndarray) -> None:
    q, qd, qdd = state
    t = dynamics_terms(MODEL, q, qd)
    np.testing.assert_allclose(
        t.M @ qdd + t.c + t.g, rne(MODEL, q, qd, qdd, with_friction=False), atol=1e-10
    )
    np.testing.assert_allclose(coriolis(MODEL, q, qd) @ qd, t.c, atol=1e-10)


@pytest.mark.parametrize("state", STATES, ids=[f"s{i}" for i in range(len(STATES))])
def test_forward_dynamics_inverts_inverse_dynamics(state: np.ndarray) -> None:
    q, qd, qdd = state
    tau = ROBOT.rne(q, qd, qdd)
    np.testing.assert_allclose(ROBOT.fdyn(q, qd, tau), qdd, atol=1e-9)
    tau_s = rne(MODEL, q, qd, qdd, coulomb_smoothing_rad_s=0.05)
    np.testing.assert_allclose(
        forward_dynamics(MODEL, q, qd, tau_s, coulomb_smoothing_rad_s=0.05), qdd, atol=1e-9
    )


def test_locked_joint_has_zero_acceleration_and_consistent_others() -> None:
    q, qd, _ = STATES[1]
    tau = np.zeros(6)
    locked = np.array([False, False, True, False, False, False])
    qdd = forward_dynamics(MODEL, q, qd, tau, locked=locked)
    assert qdd[2] == 0.0
    # The free rows of M qdd = tau - c - g - f hold; row 2 carries the lock torque.
    t = dynamics_terms(MODEL, q, qd)
    res = t.M @ qdd - (tau - t.c - t.g - friction(MODEL, qd))
    np.testing.assert_allclose(res[~locked], 0.0, atol=1e-9)


def _total_energy(plant: Plant) -> float:
    return kinetic_energy(MODEL, plant.q_rad, plant.qd_rad_s) + potential_energy(MODEL, plant.q_rad)


def test_energy_is_conserved_without_friction_and_torque() -> None:
    # Free fall from a bent pose with friction off: RK4 at 1 ms, 1 s.
    q0 = np.array([0.3, 0.5, -0.4, 0.6, 0.8, -0.3])
    plant = Plant(
        MODEL,
        q0,
        qd_rad_s=[0.5, -0.3, 0.2, 1.0, -1.0, 0.5],
        integrator="rk4",
        with_friction=False,
        enforce_limits=False,
    )
    E0 = _total_energy(plant)
    swing = 0.0
    for _ in range(1000):
        plant.advance(np.zeros(6), 1e-3)
        swing = max(swing, kinetic_energy(MODEL, plant.q_rad, plant.qd_rad_s))
    drift = abs(_total_energy(plant) - E0)
    assert swing > 5.0  # the arm really moved (J of kinetic energy)
    assert drift < 1e-6 * swing


def _semi_implicit_energy_error(h: float, steps: int) -> tuple[float, float]:
    q0 = np.array([0.3, 0.5, -0.4, 0.6, 0.8, -0.3])
    plant = Plant(MODEL, q0, with_friction=False, enforce_limits=False)
    E0 = _total_energy(plant)
    err = swing = 0.0
    for _ in range(steps):
        plant.advance(np.zeros(6), h)
        err = max(err, abs(_total_energy(plant) - E0))
        swing = max(swing, kinetic_energy(MODEL, plant.q_rad, plant.qd_rad_s))
    return err, swing


def test_semi_implicit_energy_error_is_first_order() -> None:
    err_1ms, swing = _semi_implicit_energy_error(1e-3, 1000)
    err_half, _ = _semi_implicit_energy_error(5e-4, 2000)
    assert err_1ms < 5e-3 * swing
    # Halving the step halves the error: a first-order method, as documented.
    assert 1.8 < err_1ms / err_half < 2.2


def test_coulomb_friction_does_not_chatter() -> None:
    # At qr joint 1's explicit friction slope gives h * slope / M11 > 1, the
    # regime where an explicit update flips the sign of qd every step.
    M11 = inertia(MODEL, MODEL.poses["qr"])[0, 0]
    slope = abs(MODEL.G[0]) * -MODEL.Tc_neg_Nm[0] / 0.01
    assert 1e-3 * slope / M11 > 1.0
    plant = Plant(MODEL, MODEL.poses["qr"], qd_rad_s=[-0.5, 0, 0, 0, 0, 0], gravity=False)
    signs = []
    for _ in range(400):
        plant.advance(np.zeros(6), 1e-3)
        signs.append(np.sign(plant.qd_rad_s[0]))
    # Friction brings joint 1 to rest without ever reversing it.
    assert all(s <= 0 for s in signs)
    assert abs(plant.qd_rad_s[0]) < 1e-3
    # Breakaway: |G1| Tc+ = 24.7 N.m; a torque of half that only creeps.
    tau = np.zeros(6)
    tau[0] = 0.5 * abs(MODEL.G[0]) * MODEL.Tc_pos_Nm[0]
    for _ in range(500):
        plant.advance(tau, 1e-3)
    assert 0 < plant.qd_rad_s[0] < 0.01


def test_bad_dynamic_inputs() -> None:
    with pytest.raises(RobotSimError, match="qd_rad_s"):
        rne(MODEL, np.zeros(6), np.zeros(5), np.zeros(6))
    with pytest.raises(RobotSimError, match="smoothing"):
        friction(MODEL, np.zeros(6), smoothing_rad_s=0.0)


def test_integrators_agree_on_a_damped_free_swing() -> None:
    # Two independent integrations of the full model (friction, gravity):
    # semi-implicit Euler at 1 ms vs RK4 with 2 sub-steps per period.
    q0 = np.array([0.3, 0.5, -0.4, 0.6, 0.8, -0.3])
    coarse = Plant(MODEL, q0, enforce_limits=False)
    fine = Plant(MODEL, q0, integrator="rk4", n_substeps=2, enforce_limits=False)
    for _ in range(200):
        coarse.advance(np.zeros(6), 1e-3)
        fine.advance(np.zeros(6), 1e-3)
    moved = np.max(np.abs(fine.q_rad - q0))
    assert moved > 0.05
    # First-order Euler error over 0.2 s: well under 1 % of the motion.
    assert np.max(np.abs(coarse.q_rad - fine.q_rad)) < 0.01 * moved

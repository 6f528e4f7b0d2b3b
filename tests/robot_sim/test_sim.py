"""The 1 kHz driver simulation: tracking, pacing, ring buffer use, faults."""

from __future__ import annotations

import numpy as np
import pytest

from robot_sim import (
    JointControllers,
    JointQuintic,
    ManualClock,
    Plant,
    ReadStatus,
    Reference,
    RobotSimError,
    Simulation,
    default_gains,
    gravload,
    puma560_model,
)

MODEL = puma560_model()
QZ = MODEL.poses["qz"]
QR = MODEL.poses["qr"]


def _sim(*, ff: bool = True, friction: bool = True, ki: float = 0.0, **kw) -> Simulation:
    gains = default_gains(MODEL, ki_ratio_per_s=ki)
    return Simulation(
        MODEL,
        controllers=JointControllers(MODEL, gains, gravity_feedforward=ff),
        plant=Plant(MODEL, QZ, with_friction=friction),
        **kw,
    )


def _track(sim: Simulation, steps: int) -> np.ndarray:
    err = np.zeros(MODEL.n)
    for _ in range(steps):
        sim.step()
        err = np.maximum(err, np.abs(sim.last_reference.q_rad - sim.q_rad))
    return err


def test_pd_gravity_tracks_the_standard_quintic() -> None:
    # The Toolbox's standard move qz -> qr in 2 s, full model with friction.
    sim = _sim()
    sim.move_joints(QR, 2.0)
    err = _track(sim, 2000)
    assert np.max(err) < 0.02
    sim.step(1000)
    assert np.max(np.abs(sim.q_rad - QR)) < 2e-3
    assert not sim.faults.any
    assert sim.counters.underruns == 0


def test_tracking_without_friction_is_tighter_and_settles_exactly() -> None:
    sim = _sim(friction=False)
    sim.move_joints(QR, 2.0)
    assert np.max(_track(sim, 2000)) < 0.005
    sim.step(1500)
    assert np.max(np.abs(sim.q_rad - QR)) < 1e-6


def test_pd_without_gravity_feedforward_sags_by_g_over_kp() -> None:
    # Closed form of a PD loop at rest: Kp (q_ref - q) = g(q).
    goal = np.array([0.2, -0.3, 0.4, 0.1, 0.3, 0.2])
    sim = _sim(ff=False, friction=False)
    sim.move_joints(goal, 1.0)
    sim.step(4000)
    kp = sim.controllers.gains.kp_Nm_rad
    sag = goal - sim.q_rad
    np.testing.assert_allclose(sag, gravload(MODEL, sim.q_rad) / kp, atol=1e-7)
    assert np.max(np.abs(sag)) > 1e-3  # the effect is real, not vanishing
    # The integral action removes it.
    sim_i = _sim(ff=False, friction=False, ki=5.0)
    sim_i.move_joints(goal, 1.0)
    sim_i.step(6000)
    assert np.max(np.abs(goal - sim_i.q_rad)) < 0.05 * np.max(np.abs(sag))


def test_higher_gain_tracks_better() -> None:
    errs = []
    for omega in (15.0, 30.0, 60.0):
        gains = default_gains(MODEL, omega_rad_s=omega)
        sim = Simulation(MODEL, controllers=JointControllers(MODEL, gains))
        sim.move_joints(QR, 2.0)
        errs.append(np.max(_track(sim, 2000)))
    assert errs[0] > errs[1] > errs[2]


def test_manual_clock_paces_to_the_realtime_factor() -> None:
    clock = ManualClock()
    sim = Simulation(MODEL, realtime_factor=2.0, clock=clock)
    sim.run_until(0.5)
    assert sim.t_s == pytest.approx(0.5)
    assert sim.counters.steps == 500
    assert clock.now() == pytest.approx(0.25, abs=1e-9)
    sim.realtime_factor = None
    sim_fast = Simulation(MODEL, clock=ManualClock())
    sim_fast.run_until(0.2)
    assert sim_fast.clock.now() == 0.0
    sim_fast.run_until(0.1)  # already past: nothing happens
    assert sim_fast.counters.steps == 200


def test_small_ring_buffer_never_drops_samples() -> None:
    sim = Simulation(MODEL, ring_capacity=8)
    traj = sim.move_joints(QR, 0.5)
    sim.step(600)
    # Every one of the 500 samples was read in order, then the buffer idled.
    assert sim.counters.steps - sim.counters.idle_periods == 500
    assert sim.counters.underruns == 0
    assert sim.ring.rejected_writes == 0
    np.testing.assert_allclose(sim.last_reference.q_rad, traj.q1)
    assert sim.motion_done


def test_underrun_holds_the_last_reference_and_is_flagged() -> None:
    sim = Simulation(MODEL)
    refs = list(JointQuintic(QZ, QR, 0.2).samples(1e-3))
    # A producer that stops early, without the end-of-motion marker.
    partial = [Reference(r.q_rad, r.qd_rad_s, r.qdd_rad_s2, last=False) for r in refs[:100]]
    sim.submit(partial)
    sim.step(150)
    assert sim.counters.underruns == 50
    assert sim.last_read_status is ReadStatus.UNDERRUN
    np.testing.assert_allclose(sim.last_reference.q_rad, partial[-1].q_rad)
    np.testing.assert_allclose(sim.last_reference.qd_rad_s, 0.0)


def test_stalled_joint_stays_put_while_others_move() -> None:
    sim = Simulation(MODEL)
    sim.stall_joint(1)
    sim.move_joints(QR, 1.0)
    sim.step(1500)
    assert sim.q_rad[1] == QZ[1]
    assert abs(sim.q_rad[2] - QR[2]) < 0.05
    assert sim.faults.stalled[1] and sim.faults.any
    # Released, the joint follows the held reference again.
    sim.stall_joint(1, stalled=False)
    sim.step(2000)
    assert abs(sim.q_rad[1] - QR[1]) < 5e-3


def test_joint_limit_is_a_hard_stop_with_a_fault_flag() -> None:
    sim = Simulation(MODEL)
    beyond = QZ.copy()
    beyond[4] = MODEL.qlim_rad[4, 1] + 0.3
    sim.submit(JointQuintic(QZ, beyond, 1.0).samples(1e-3))
    sim.step(1500)
    assert sim.q_rad[4] == pytest.approx(MODEL.qlim_rad[4, 1])
    assert sim.faults.joint_limit[4]
    assert not sim.faults.joint_limit[[0, 1, 2, 3, 5]].any()
    sim.faults.clear()
    assert not sim.faults.joint_limit.any()


def test_torque_is_clamped_and_saturation_flagged() -> None:
    sim = Simulation(MODEL)
    step = QZ.copy()
    step[0] = 1.0  # a 1 rad reference step: Kp * 1 rad >> tau_max
    sim.submit([Reference(step, np.zeros(6), np.zeros(6), last=True)])
    sim.step(1)
    assert sim.faults.torque_saturated[0]
    assert abs(sim.plant.last_tau_Nm[0]) == pytest.approx(MODEL.tau_max_Nm[0])
    assert np.all(np.abs(sim.plant.last_tau_Nm) <= MODEL.tau_max_Nm)


def test_move_line_and_abort() -> None:
    q0 = np.array([0.1, 0.5, -0.5, 0.2, 0.4, 0.1])
    sim = Simulation(MODEL, q0_rad=q0)
    T_goal = sim.T_base_ee()
    T_goal[:3, 3] += [0.0, 0.1, -0.1]
    sim.move_line(T_goal, 1.0)
    sim.step(1500)
    np.testing.assert_allclose(sim.T_base_ee()[:3, 3], T_goal[:3, 3], atol=2e-3)
    sim.move_joints(QZ, 2.0)
    sim.step(100)
    sim.abort()
    assert sim.motion_done
    held = sim.q_rad
    sim.step(500)
    assert np.max(np.abs(sim.q_rad - held)) < 0.05


def test_bad_simulation_inputs() -> None:
    with pytest.raises(RobotSimError, match="dt_s"):
        Simulation(MODEL, dt_s=0.0)
    with pytest.raises(RobotSimError, match="realtime_factor"):
        Simulation(MODEL, realtime_factor=-1.0)
    sim = Simulation(MODEL)
    with pytest.raises(RobotSimError, match="q_goal_rad"):
        sim.move_joints(np.full(6, 4.0), 1.0)
    with pytest.raises(RobotSimError, match="joint"):
        sim.stall_joint(6)
    with pytest.raises(RobotSimError, match="workcell"):
        sim.close_gripper()
    with pytest.raises(RobotSimError, match="integrator"):
        Plant(MODEL, QZ, integrator="euler")

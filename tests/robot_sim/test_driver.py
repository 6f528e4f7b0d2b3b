"""The Puma driver in-process: supervised motions, faults, gripper, camera, frames.

Poses are checked against forward kinematics of the measured joints
(computed here, independently of the driver's own bookkeeping).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator

import numpy as np
import pytest

from robot_sim import fkine, ikine_puma, puma560_model
from robot_sim.driver import DEMO_LAYOUT, OBJECT_NAME, PumaDriver, nearest_ik
from robot_sim.errors import RobotSimError
from robot_sim.protocol import as_list, grasp_pose
from robot_sim.sim import ManualClock
from robot_sim.viewer import RecordingViewer
from robot_sim.vision import expected_reliability

MODEL = puma560_model()
T_EE_TCP = np.eye(4)
T_EE_TCP[2, 3] = 0.10


def tcp_of(q: list[float]) -> np.ndarray:
    return fkine(MODEL, np.array(q)) @ T_EE_TCP


@pytest.fixture
def driver() -> Iterator[PumaDriver]:
    d = PumaDriver(seed=3, realtime_factor=0, viewer=RecordingViewer())
    d.start()
    yield d
    d.stop()


def margin_deg(q: np.ndarray) -> float:
    lo, hi = MODEL.qlim_rad[:, 0], MODEL.qlim_rad[:, 1]
    return math.degrees(float(min(np.min(q - lo), np.min(hi - q))))


def test_layout_is_reachable_with_room_to_spare() -> None:
    """Every corner of the pick area, the place spot and the via points have an
    in-limit IK solution at least 8 deg from every joint limit."""
    lay = DEMO_LAYOUT
    z = lay.object_z_m
    pts = [
        (x, y, zz) for x in lay.pick_x_range_m for y in lay.pick_y_range_m for zz in (z, z + 0.08)
    ] + [(*lay.place_xy_m, z), (*lay.place_xy_m, z + 0.08)]
    for p in pts:
        sols = ikine_puma(MODEL, grasp_pose(*p) @ np.linalg.inv(T_EE_TCP))
        assert sols, p
        assert max(margin_deg(q) for q in sols) >= 8.0, p


def test_home_pose_is_the_layout_home(driver: PumaDriver) -> None:
    st = driver.op_state()
    T = tcp_of(st["home_q_rad"])
    np.testing.assert_allclose(T[:3, 3], DEMO_LAYOUT.home_tcp_m, atol=1e-9)
    np.testing.assert_allclose(T, grasp_pose(*DEMO_LAYOUT.home_tcp_m), atol=1e-9)


def test_nearest_ik_reaches_the_pose_and_stays_near() -> None:
    rng = np.random.default_rng(5)
    q_ref = np.array(PumaDriver(seed=0, realtime_factor=0).home_q)
    for _ in range(20):
        x, y = rng.uniform(*DEMO_LAYOUT.pick_x_range_m), rng.uniform(*DEMO_LAYOUT.pick_y_range_m)
        T = grasp_pose(x, y, DEMO_LAYOUT.object_z_m) @ np.linalg.inv(T_EE_TCP)
        q = nearest_ik(MODEL, T, q_ref)
        assert q is not None and MODEL.within_limits(q)
        np.testing.assert_allclose(fkine(MODEL, q), T, atol=1e-9)
        # No other solution (with wrist turns) is closer in the max norm.
        for other in ikine_puma(MODEL, T):
            for k4 in (-1, 0, 1):
                for k6 in (-1, 0, 1):
                    c = other + 2 * math.pi * np.array([0, 0, 0, k4, 0, k6])
                    if MODEL.within_limits(c):
                        assert np.abs(q - q_ref).max() <= np.abs(c - q_ref).max() + 1e-12


def test_move_pose_and_line_reach_the_target(driver: PumaDriver) -> None:
    x, y = 0.55, -0.2
    z = DEMO_LAYOUT.object_z_m
    T_above = grasp_pose(x, y, z + 0.08)
    driver.op_move_pose(as_list(T_above), 1.0)
    res = driver.op_wait(5.0)
    assert res["state"] == "done" and res["fault"] is None and not res["timeout"]
    q = driver.op_state()["q_rad"]
    assert np.linalg.norm(tcp_of(q)[:3, 3] - T_above[:3, 3]) < 0.01
    assert res["elapsed_s"] >= 1.0
    T_down = grasp_pose(x, y, z)
    driver.op_move_line(as_list(T_down), 0.5)
    res = driver.op_wait(5.0)
    assert res["state"] == "done"
    st = driver.op_state()
    np.testing.assert_allclose(np.array(st["T_world_tcp"]), tcp_of(st["q_rad"]), atol=1e-12)
    assert np.linalg.norm(tcp_of(st["q_rad"])[:3, 3] - T_down[:3, 3]) < 0.01
    assert st["underruns"] == 0


def test_bad_motion_requests_name_the_element(driver: PumaDriver) -> None:
    q = list(driver.home_q)
    q[2] = 3.0  # beyond +-135 deg
    with pytest.raises(RobotSimError, match=r"move_joints.q_rad: joint 2 goal lies outside"):
        driver.op_move_joints(q, 1.0)
    with pytest.raises(RobotSimError, match=r"move_pose.T_world_tcp: pose is unreachable"):
        driver.op_move_pose(as_list(grasp_pose(2.0, 0.0, 0.3)), 1.0)
    with pytest.raises(RobotSimError, match=r"move_line.T_world_tcp"):
        driver.op_move_line(as_list(grasp_pose(2.0, 0.0, 0.3)), 1.0)
    with pytest.raises(RobotSimError, match=r"move_pose.duration_s: must be a finite"):
        driver.op_move_pose(as_list(grasp_pose(0.5, 0.0, 0.4)), float("nan"))
    bad = grasp_pose(0.5, 0.0, 0.4)
    bad[0, 0] = 2.0
    with pytest.raises(RobotSimError, match=r"not a proper rotation"):
        driver.op_move_pose(as_list(bad), 1.0)
    with pytest.raises(RobotSimError, match=r"fault.kind"):
        driver.op_fault("melt")
    with pytest.raises(RobotSimError, match=r"fault.joint: must be a joint index 0..5"):
        driver.op_fault("stall_joint", 6)


def test_stalled_joint_aborts_the_motion_with_a_fault(driver: PumaDriver) -> None:
    q0 = np.array(driver.op_state()["q_rad"])
    driver.op_fault("stall_joint", 0)
    goal = q0.copy()
    goal[0] -= 0.5
    goal[1] += 0.1
    driver.op_move_joints(list(goal), 1.0)
    res = driver.op_wait(5.0)
    assert res["state"] == "fault"
    assert "joint 0" in res["fault"] and "stalled" in res["fault"]
    st = driver.op_state()
    assert st["motion_done"] and st["faults"]["stalled"] == [0]
    assert st["q_rad"][0] == pytest.approx(q0[0], abs=1e-9)  # locked in place
    # A joint the motion does not need is no obstacle once the fault is cleared.
    driver.op_fault("clear")
    driver.op_move_joints(list(goal), 1.0)
    assert driver.op_wait(5.0)["state"] == "done"


def test_abort_stops_the_arm_short_of_its_goal(driver: PumaDriver) -> None:
    q0 = np.array(driver.op_state()["q_rad"])
    goal = q0.copy()
    goal[0] += 1.0
    driver.op_move_joints(list(goal), 4.0)
    driver.op_wait_sim(0.8)
    driver.op_abort()
    st = driver.op_state()
    assert st["motion"]["state"] == "aborted" and st["motion_done"]
    driver.op_wait_sim(0.5)
    st = driver.op_state()
    assert abs(st["q_rad"][0] - goal[0]) > 0.3
    assert max(abs(v) for v in st["qd_rad_s"]) < 0.05


def test_wait_sim_advances_simulated_time(driver: PumaDriver) -> None:
    t0 = driver.op_state()["t_s"]
    out = driver.op_wait_sim(0.25)
    assert out["t_s"] - t0 == pytest.approx(0.25, abs=driver.sim.dt_s * 5 + 1e-9)


def test_idle_driver_does_not_step(driver: PumaDriver) -> None:
    driver.op_wait_sim(0.05)
    t0 = driver.op_state()["t_s"]
    # the loop passes its idle branch a few times (a bounded wait for that
    # event, not a fixed sleep) and integrates nothing meanwhile
    passes, deadline = driver.idle_passes, time.monotonic() + 30
    while driver.idle_passes < passes + 3:
        assert time.monotonic() < deadline, "the driver loop never went idle"
        time.sleep(0.01)
    assert driver.op_state()["t_s"] == t0


def test_pick_with_gripper_and_release_on_the_place_spot(driver: PumaDriver) -> None:
    st = driver.op_state()
    p_obj = np.array(st["objects"][OBJECT_NAME]["T_world_obj"])[:3, 3]
    loc = driver.op_locate(16)
    assert loc["success"] and loc["cost"] == 16
    assert np.linalg.norm(np.array(loc["estimate_xy_m"]) - p_obj[:2]) <= 0.003
    x, y = loc["estimate_xy_m"]
    z = DEMO_LAYOUT.object_z_m
    driver.op_move_pose(as_list(grasp_pose(x, y, z + 0.08)), 1.0)
    driver.op_wait(5)
    driver.op_move_line(as_list(grasp_pose(x, y, z)), 0.5)
    driver.op_wait(5)
    g = driver.op_gripper(True)
    assert g["held"] == OBJECT_NAME and g["width_m"] == pytest.approx(0.04)
    px, py = DEMO_LAYOUT.place_xy_m
    driver.op_move_line(as_list(grasp_pose(x, y, z + 0.08)), 0.5)
    driver.op_wait(5)
    driver.op_move_pose(as_list(grasp_pose(px, py, z + 0.08)), 1.0)
    driver.op_wait(5)
    # The held box rides with the TCP (frozen relative pose).
    st = driver.op_state()
    T_tcp = np.array(st["T_world_tcp"])
    T_obj = np.array(st["objects"][OBJECT_NAME]["T_world_obj"])
    assert np.linalg.norm(T_obj[:3, 3] - T_tcp[:3, 3]) < 0.012
    driver.op_move_line(as_list(grasp_pose(px, py, z)), 0.5)
    driver.op_wait(5)
    assert driver.op_gripper(False)["object"] == OBJECT_NAME
    T_obj = np.array(driver.op_state()["objects"][OBJECT_NAME]["T_world_obj"])
    assert np.linalg.norm(T_obj[:2, 3] - [px, py]) < 0.015
    assert T_obj[2, 3] == pytest.approx(z)  # resting on the table


def test_blind_camera_and_the_closed_form_reliability(driver: PumaDriver) -> None:
    driver.op_fault("blind_camera")
    out = driver.op_locate(4)
    assert not out["success"] and out["reason"] == "camera blind" and out["estimate_xy_m"] is None
    assert driver.op_state()["located"] is None
    # The layout's camera makes one picture succeed with probability ~0.55,
    # the figure the pick-and-place net declares for locate_avg1.
    lay = DEMO_LAYOUT
    assert expected_reliability(1, lay.camera_sigma_m, lay.locate_tolerance_m) == pytest.approx(
        0.55, abs=0.005
    )
    assert out["reliability"] == pytest.approx(1 - math.exp(-4 * 0.003**2 / (2 * 0.002374**2)))
    driver.op_fault("clear")
    assert driver.op_locate(16)["success"]


def test_reset_workcell_is_seeded_and_inside_the_pick_area(driver: PumaDriver) -> None:
    a = driver.op_reset_workcell(11)["T_world_obj"]
    b = driver.op_reset_workcell(12)["T_world_obj"]
    assert driver.op_reset_workcell(11)["T_world_obj"] == a
    assert a != b
    for T in (np.array(a), np.array(b)):
        assert DEMO_LAYOUT.pick_x_range_m[0] <= T[0, 3] <= DEMO_LAYOUT.pick_x_range_m[1]
        assert DEMO_LAYOUT.pick_y_range_m[0] <= T[1, 3] <= DEMO_LAYOUT.pick_y_range_m[1]
    st = driver.op_state()
    assert st["gripper"]["held"] is None and st["located"] is None
    with pytest.raises(RobotSimError, match=r"reset_workcell\.seed"):
        driver.op_reset_workcell(-1)


def test_frames_at_30_hz_of_simulated_time(driver: PumaDriver) -> None:
    viewer = driver.viewer
    assert isinstance(viewer, RecordingViewer)
    driver.op_set_label("approach")
    q = list(driver.home_q)
    q[0] += 0.3
    driver.op_move_joints(q, 1.2)
    driver.op_wait(5)
    moving = [s for s, _ in viewer.frames if s.t_s > 0]
    times = np.array([s.t_s for s in moving])
    assert len(times) >= 36  # 1.2 s of motion at 30 Hz, plus settling
    gaps = np.diff(times)
    assert np.median(gaps) == pytest.approx(1 / 30, abs=0.006)
    assert moving[-1].label == "approach"
    # The frame shows the measured arm: its last link frame is fkine of q.
    last = moving[-1]
    np.testing.assert_allclose(
        last.T_world_links[-1], fkine(MODEL, np.array(driver.op_state()["q_rad"])), atol=1e-3
    )


@pytest.mark.parametrize("factor", [1.0, 4.0])
def test_pacing_follows_the_realtime_factor(factor: float) -> None:
    """With an injected clock, clock time spent = simulated time / factor, exactly
    (each busy period is paced from its start; idle periods take no steps)."""
    clock = ManualClock()
    d = PumaDriver(realtime_factor=factor, clock=clock)
    d.start()
    try:
        q = list(d.home_q)
        q[0] += 0.2
        d.op_move_joints(q, 0.4)
        d.op_wait(5)
        d.op_wait_sim(0.1)
        t_sim = d.op_state()["t_s"]
    finally:
        d.stop()
    assert t_sim >= 0.5
    assert clock.t_s == pytest.approx(t_sim / factor, rel=1e-9)


def test_final_pose_is_sent_when_a_motion_ends(driver: PumaDriver) -> None:
    q = list(driver.home_q)
    q[1] += 0.15
    driver.op_move_joints(q, 0.37)
    driver.op_wait(5)
    t_end = driver.op_state()["t_s"]
    deadline = time.monotonic() + 30  # the sim thread hands over the idle frame
    while driver.viewer.frames[-1][0].t_s != t_end and time.monotonic() < deadline:
        time.sleep(0.01)
    last = driver.viewer.frames[-1][0]
    assert last.t_s == t_end
    np.testing.assert_allclose(
        last.T_world_links[-1], fkine(MODEL, np.array(driver.op_state()["q_rad"])), atol=1e-12
    )


class _ViewerThatStartsAMotion(RecordingViewer):
    """Issues a motion from inside the first frame update, i.e. between the
    simulation thread's 'idle, send a frame' pass and its next pass: the
    interleaving that once killed the thread (pacing read a step count it
    had not taken yet) and left every later wait hanging."""

    def __init__(self) -> None:
        super().__init__()
        self.driver: PumaDriver | None = None
        self.fired = False

    def update(self, state) -> None:  # type: ignore[no-untyped-def]
        super().update(state)
        if not self.fired and self.driver is not None:
            self.fired = True
            q = np.array(self.driver.home_q) + np.array([0.1, 0, 0, 0, 0, 0])
            self.driver.op_move_joints(q.tolist(), 0.2)


@pytest.mark.parametrize("factor", [0.0, 5.0])
def test_a_request_arriving_while_a_frame_is_sent_is_served(factor: float) -> None:
    viewer = _ViewerThatStartsAMotion()
    d = PumaDriver(seed=1, realtime_factor=factor, viewer=viewer)
    viewer.driver = d
    d.start()
    try:
        deadline = time.monotonic() + 20
        while not viewer.fired and time.monotonic() < deadline:
            time.sleep(0.01)
        assert viewer.fired
        result = d.op_wait(5.0)
        assert result["state"] == "done" and result["timeout"] is False, result
        assert d._thread is not None and d._thread.is_alive()
    finally:
        d.stop()

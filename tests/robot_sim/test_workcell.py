"""Workcell: table, objects, gripper grasp and release."""

from __future__ import annotations

import numpy as np
import pytest

from robot_sim import (
    Gripper,
    Puma560,
    RobotSimError,
    Simulation,
    Table,
    Workcell,
    WorkObject,
    translation,
)

ROBOT = Puma560()
TABLE = Table(height_m=0.6, x_range_m=(0.2, 0.9), y_range_m=(-0.6, 0.6))


def _cell_with_block_under_tcp(q: np.ndarray, offset_m: np.ndarray) -> tuple[Workcell, np.ndarray]:
    cell = Workcell(TABLE, gripper=Gripper(max_width_m=0.08, tolerance_m=0.01))
    tcp = cell.tcp_pose(ROBOT.fkine(q))
    block = WorkObject("block", translation(*(tcp[:3, 3] + offset_m)), (0.04, 0.05, 0.06))
    cell.add(block)
    return cell, tcp


def _q_above_table() -> np.ndarray:
    # Flange 10 cm above a point over the table, tool pointing down.
    T = np.diag([1.0, -1.0, -1.0, 1.0])
    T[:3, 3] = (0.3, -0.15, TABLE.height_m + 0.03 + 0.10)
    return ROBOT.ikine(T)[0]


Q_GRASP = _q_above_table()


def test_grasp_within_tolerance_and_follow_the_tcp() -> None:
    cell, tcp = _cell_with_block_under_tcp(Q_GRASP, np.array([0.005, -0.004, 0.003]))
    assert cell.close_gripper(ROBOT.fkine(Q_GRASP)) == "block"
    assert cell.gripper.held == "block"
    assert cell.gripper.width_m == pytest.approx(0.04)  # jaws rest on the block
    T_tcp_obj = np.linalg.inv(tcp) @ cell.objects["block"].T_world_obj
    q2 = Q_GRASP + np.array([0.3, -0.2, 0.1, 0.4, -0.3, 0.5])
    cell.update(ROBOT.fkine(q2))
    tcp2 = cell.tcp_pose(ROBOT.fkine(q2))
    # Rigidly attached: same pose relative to the TCP after the move.
    np.testing.assert_allclose(
        np.linalg.inv(tcp2) @ cell.objects["block"].T_world_obj, T_tcp_obj, atol=1e-12
    )


def test_no_grasp_outside_tolerance() -> None:
    cell, _ = _cell_with_block_under_tcp(Q_GRASP, np.array([0.009, 0.009, 0.0]))  # 12.7 mm
    assert cell.close_gripper(ROBOT.fkine(Q_GRASP)) is None
    assert cell.gripper.held is None
    assert cell.gripper.width_m == 0.0  # closed on nothing
    before = cell.objects["block"].T_world_obj.copy()
    cell.update(ROBOT.fkine(Q_GRASP + 0.2))
    np.testing.assert_allclose(cell.objects["block"].T_world_obj, before)


def test_object_wider_than_the_jaws_is_not_grasped() -> None:
    cell = Workcell(TABLE, gripper=Gripper(max_width_m=0.03, width_m=0.03))
    tcp = cell.tcp_pose(ROBOT.fkine(Q_GRASP))
    cell.add(WorkObject("wide", translation(*tcp[:3, 3]), (0.04, 0.05, 0.06)))
    assert cell.close_gripper(ROBOT.fkine(Q_GRASP)) is None


def test_release_drops_onto_table_or_floor() -> None:
    cell, _ = _cell_with_block_under_tcp(Q_GRASP, np.zeros(3))
    cell.close_gripper(ROBOT.fkine(Q_GRASP))
    assert cell.open_gripper() == "block"
    obj = cell.objects["block"]
    x, y = obj.position_m[:2]
    assert TABLE.covers(x, y)
    assert obj.position_m[2] == pytest.approx(TABLE.height_m + 0.03)  # half its height
    np.testing.assert_allclose(obj.T_world_obj[:3, 2], [0, 0, 1], atol=1e-12)  # lands flat
    assert cell.gripper.width_m == cell.gripper.max_width_m and cell.gripper.held is None
    # Off the table it falls to the floor.
    cell2 = Workcell(TABLE, gripper=Gripper())
    cell2.add(WorkObject("b", translation(0.0, 0.0, 1.0), (0.04, 0.04, 0.04)))
    cell2.T_ee_tcp = np.eye(4)
    cell2.T_world_base = translation(0.0, 0.0, 0.0)
    T_ee = translation(0.0, 0.0, 1.0)
    assert cell2.close_gripper(T_ee) == "b"
    assert cell2.open_gripper() == "b"
    assert cell2.objects["b"].position_m[2] == pytest.approx(0.02)


def test_simulation_carries_the_grasped_object() -> None:
    cell, _ = _cell_with_block_under_tcp(Q_GRASP, np.zeros(3))
    sim = Simulation(ROBOT.model, q0_rad=Q_GRASP, workcell=cell)
    assert sim.close_gripper() == "block"
    goal = Q_GRASP + np.array([0.4, -0.1, 0.1, 0.0, 0.0, 0.0])
    sim.move_joints(goal, 0.5)
    sim.step(800)
    tcp = cell.tcp_pose(sim.T_base_ee())
    np.testing.assert_allclose(cell.objects["block"].position_m, tcp[:3, 3], atol=1e-9)
    assert sim.open_gripper() == "block"


def test_bad_workcell_inputs() -> None:
    with pytest.raises(RobotSimError, match="table"):
        Table(height_m=-1.0, x_range_m=(0, 1), y_range_m=(0, 1))
    with pytest.raises(RobotSimError, match="x_range_m"):
        Table(height_m=0.5, x_range_m=(1, 0), y_range_m=(0, 1))
    with pytest.raises(RobotSimError, match="size_m"):
        WorkObject("x", np.eye(4), (0.1, 0.0, 0.1))
    cell = Workcell(TABLE)
    cell.add(WorkObject("x", np.eye(4), (0.1, 0.1, 0.1)))
    with pytest.raises(RobotSimError, match="already exists"):
        cell.add(WorkObject("x", np.eye(4), (0.1, 0.1, 0.1)))

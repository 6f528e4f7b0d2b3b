"""The Puma driver process: the simulated user-space part of paper Fig. 3.

A long-running process that owns the 1 kHz :class:`~robot_sim.sim.Simulation`
(controllers, plant, ring buffer), the workcell with its camera and the
scene viewer, and serves RSI requests (:mod:`robot_sim.rsi`) on a Unix
domain socket, one JSON line per request (:mod:`robot_sim.protocol`).

Run::

    python -m robot_sim.driver --socket /tmp/puma.sock [--viser-port 8080 | --no-viewer]
        [--viser-host 127.0.0.1] [--realtime-factor 1.0] [--seed 0]

It prints one line containing ``ready`` once it accepts connections; SIGTERM
or SIGINT stop it (viewer closed, socket removed). ``--realtime-factor 1``
paces simulated time to the wall clock (demo), ``0`` runs as fast as it can
(tests, learning); without the flag the factor comes from the environment
variable ``RTM_PUMA_REALTIME_FACTOR`` (default 1), so ``rtm serve`` can run
its robot fast for repeated learning runs without editing the local file;
``--seed`` likewise defaults to ``RTM_PUMA_SEED`` (default 0).

Time only flows while something happens: the simulation steps while a motion
is queued or settling, or while a request waits on simulated time (camera
pictures, gripper); an idle, settled arm is not integrated (its state is
static), so an idle driver costs no CPU.

Motion supervision (the driver's part of "error: recovery needed"): a joint
whose measured angle lags its reference by more than ``TRACKING_LIMIT_RAD``
(a stalled joint, a blocked arm) or a joint limit hit aborts the motion and
latches a fault that :meth:`PumaDriver.wait` reports.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import signal
import socket
import socketserver
import sys
import threading
import time
import traceback
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from robot_sim import protocol
from robot_sim.errors import RobotSimError
from robot_sim.kinematics import ikine_puma, link_frames
from robot_sim.model import SerialModel
from robot_sim.protocol import as_list, grasp_pose
from robot_sim.puma560 import puma560_model
from robot_sim.sim import Clock, Simulation, WallClock
from robot_sim.trace import TraceWriter
from robot_sim.viewer import SceneState, SceneViewer
from robot_sim.vision import Camera, LocateAlgorithm, expected_reliability
from robot_sim.workcell import Table, Workcell, WorkObject

REALTIME_FACTOR_ENV = "RTM_PUMA_REALTIME_FACTOR"
"""Environment variable giving the default of ``--realtime-factor``."""

SEED_ENV = "RTM_PUMA_SEED"
"""Environment variable giving the default of ``--seed``."""

TRACKING_LIMIT_RAD = 0.05
"""Largest |q - q_ref| on any joint during a motion before it is aborted."""

SETTLE_Q_RAD = 2e-3
"""A finished motion is settled when every joint is this close to the goal ..."""

SETTLE_QD_RAD_S = 0.02
"""... and slower than this."""

SETTLE_TIMEOUT_S = 0.5
"""Simulated time a finished motion may take to settle before it is reported anyway."""

CHUNK_STEPS = 5
"""Control periods run per lock hold (requests wait at most this long)."""

FRAME_PERIOD_S = 1.0 / 30.0
"""Simulated time between scene frames (30 Hz at realtime factor 1)."""


@dataclass(frozen=True)
class CellLayout:
    """Where things are in the demo workcell (world frame = robot base, metres).

    Attributes:
        table: The table top.
        object_size_m: The box to pick (x, y, z); 4 cm fits the 8 cm jaws.
        pick_x_range_m: Range of the object's x on reset (seeded draw).
        pick_y_range_m: Range of its y.
        place_xy_m: Where the object must end up.
        home_tcp_m: TCP position of the home pose (grasp orientation).
        camera_sigma_m: Per-axis noise of one picture.
        locate_tolerance_m: Success radius of locate (camera sigma chosen so
            one picture succeeds with probability ~0.55, the net's figure).
        time_per_picture_s: Camera acquisition time.
    """

    table: Table = field(default_factory=lambda: Table(0.30, (0.20, 0.90), (-0.50, 0.50)))
    object_size_m: tuple[float, float, float] = (0.04, 0.04, 0.06)
    pick_x_range_m: tuple[float, float] = (0.50, 0.60)
    pick_y_range_m: tuple[float, float] = (-0.25, -0.12)
    place_xy_m: tuple[float, float] = (0.45, 0.30)
    home_tcp_m: tuple[float, float, float] = (0.55, 0.0, 0.50)
    camera_sigma_m: float = 0.002374
    locate_tolerance_m: float = 0.003
    time_per_picture_s: float = 0.1

    @property
    def object_z_m(self) -> float:
        """Height of the object's centre when it rests on the table."""
        return self.table.height_m + self.object_size_m[2] / 2.0

    def place_pose(self) -> np.ndarray:
        """World TCP pose that puts the object's centre on the place spot."""
        return grasp_pose(self.place_xy_m[0], self.place_xy_m[1], self.object_z_m)

    def object_pose(self, seed: int) -> np.ndarray:
        """Seeded start pose of the object (upright, on the table)."""
        rng = np.random.default_rng([seed, 7])
        T = np.eye(4)
        T[:3, 3] = (
            rng.uniform(*self.pick_x_range_m),
            rng.uniform(*self.pick_y_range_m),
            self.object_z_m,
        )
        return T


DEMO_LAYOUT = CellLayout()
OBJECT_NAME = "box"


def nearest_ik(model: SerialModel, T_base_ee: np.ndarray, q_ref: np.ndarray) -> np.ndarray | None:
    """The in-limit IK solution nearest to ``q_ref``, wrist angles unwrapped by 2 pi.

    The Puma's analytic IK (Paul, Shimano and Mayer 1981; Corke 2017 section
    7.2.2.2) gives up to eight solutions; q4 and q6 may also be shifted by
    +-2 pi within their +-266 deg range. The nearest keeps moves short.
    """
    best: np.ndarray | None = None
    best_d = math.inf
    for q in ikine_puma(model, T_base_ee):
        for k4 in (-1, 0, 1):
            for k6 in (-1, 0, 1):
                c = q.copy()
                c[3] += 2 * math.pi * k4
                c[5] += 2 * math.pi * k6
                if not model.within_limits(c):
                    continue
                d = float(np.max(np.abs(c - q_ref)))
                if d < best_d:
                    best, best_d = c, d
    return best


@dataclass
class Motion:
    """A queued motion and its supervision state."""

    ident: int
    goal_q: np.ndarray
    state: str = "moving"  # moving | settling | done | fault | aborted
    fault: str | None = None
    settle_until_s: float = 0.0
    t_start_s: float = 0.0


class PumaDriver:
    """The simulated Puma with its workcell, served to RSI clients.

    Args:
        seed: Seeds the camera noise and the object's start pose.
        realtime_factor: Simulated seconds per wall second; 0 = unpaced.
        viewer: Scene viewer fed at 30 Hz of simulated time (None: none).
        layout: The workcell layout.
        clock: Time source of the pacing (default the wall clock; tests
            inject :class:`~robot_sim.sim.ManualClock`).
        trace: Records joint states and task frames at the driver's rate
            (:mod:`robot_sim.trace`); None: no trace.
    """

    def __init__(
        self,
        *,
        seed: int = 0,
        realtime_factor: float = 1.0,
        viewer: SceneViewer | None = None,
        layout: CellLayout = DEMO_LAYOUT,
        clock: Clock | None = None,
        trace: TraceWriter | None = None,
    ) -> None:
        if not (math.isfinite(realtime_factor) and realtime_factor >= 0):
            raise RobotSimError("realtime_factor", f"must be >= 0, got {realtime_factor!r}")
        self.layout = layout
        self.seed = int(seed)
        self.realtime_factor = float(realtime_factor)
        self.viewer = viewer
        self.clock: Clock = clock if clock is not None else WallClock()
        self.trace = trace
        self.workcell = Workcell(
            layout.table,
            [WorkObject(OBJECT_NAME, layout.object_pose(self.seed), layout.object_size_m)],
        )
        self.model = puma560_model()
        self.home_q = self._home_q()
        self.sim = Simulation(self.model, q0_rad=self.home_q, workcell=self.workcell)
        self.workcell.update(self.sim.T_base_ee())
        self.camera = Camera(
            layout.camera_sigma_m, seed=self.seed, time_per_picture_s=layout.time_per_picture_s
        )
        self.cond = threading.Condition()
        self.label = "idle"
        self.located: protocol.Located | None = None
        self._motion: Motion | None = None
        self._motions = 0
        self._resets = 0
        self._timers: list[float] = []
        self._last_frame_t = -math.inf
        self._frame_dirty = True
        self._stopping = False
        self._thread: threading.Thread | None = None
        self.frames_sent = 0
        self.idle_passes = 0  # passes of the loop that found nothing to do (tests wait on it)

    # -- life cycle -------------------------------------------------------------------
    def _home_q(self) -> np.ndarray:
        x, y, z = self.layout.home_tcp_m
        sols = ikine_puma(self.model, self._base_ee(grasp_pose(x, y, z)))
        if not sols:
            raise RobotSimError("layout.home_tcp_m", "home pose is unreachable")
        lo, hi = self.model.qlim_rad[:, 0], self.model.qlim_rad[:, 1]
        # The solution farthest from every joint limit: room to move from home.
        return max(sols, key=lambda q: float(min(np.min(q - lo), np.min(hi - q))))

    def start(self) -> None:
        """Start the simulation thread."""
        self._thread = threading.Thread(target=self._loop, name="puma-sim", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the simulation thread and close the viewer."""
        with self.cond:
            self._stopping = True
            self.cond.notify_all()
        if self._thread is not None:
            self._thread.join(timeout=5)
        if self.trace is not None:
            self.trace.flush()
        if self.viewer is not None:
            self.viewer.close()

    # -- geometry -----------------------------------------------------------------------
    def _base_ee(self, T_world_tcp: np.ndarray) -> np.ndarray:
        wc = self.workcell
        return np.linalg.inv(wc.T_world_base) @ T_world_tcp @ np.linalg.inv(wc.T_ee_tcp)

    def _world_tcp(self, q: np.ndarray) -> np.ndarray:
        return self.workcell.tcp_pose(link_frames(self.sim.model, q)[-1])

    # -- the simulation thread ----------------------------------------------------------
    def _busy(self) -> bool:
        m = self._motion
        # A timer whose deadline has passed keeps nothing busy: its waiter is
        # about to wake, and stepping on until it runs would advance simulated
        # time by however long the scheduler takes to run it (at realtime
        # factor 0, tens of milliseconds of simulated time under load).
        t = self.sim.t_s
        return (
            (not self.sim.motion_done)
            or any(deadline > t + 1e-9 for deadline in self._timers)
            or (m is not None and m.state in ("moving", "settling"))
        )

    def _loop(self) -> None:
        try:
            self._run_loop()
        except Exception:  # a dead sim thread must not leave requests waiting forever
            traceback.print_exc(file=sys.stderr)
            with self.cond:
                self._stopping = True
                self.cond.notify_all()

    def _run_loop(self) -> None:
        origin: tuple[float, int] | None = None
        k = self.sim.counters.steps
        while True:
            frame = None
            stepped = False
            with self.cond:
                if self._stopping:
                    return
                if not self._busy():
                    origin = None
                    if self.trace is not None:
                        self.trace.flush()
                    frame = self._frame(force=self._frame_dirty)
                    if frame is None:
                        self.idle_passes += 1
                        self.cond.wait(0.05)
                        continue
                else:
                    self.sim.step(CHUNK_STEPS)
                    self._supervise()
                    if self.trace is not None:
                        self._trace_sample()
                    self.cond.notify_all()
                    frame = self._frame()
                    k = self.sim.counters.steps
                    stepped = True
            if frame is not None and self.viewer is not None:
                self.viewer.update(frame)
                self.frames_sent += 1
            if not stepped:
                # Only frames were sent; pacing applies to simulation steps
                # (a request may have made the driver busy meanwhile: the next
                # pass steps and starts a new paced period).
                continue
            r = self.realtime_factor
            if r > 0:
                now = self.clock.now()
                if origin is None:
                    # A busy period starts: its first step is due one chunk from now.
                    origin = (now, k - CHUNK_STEPS)
                due = origin[0] + (k - origin[1]) * self.sim.dt_s / r
                if due > now:
                    self.clock.sleep(due - now)
                elif now - due > 0.25:
                    origin = (now, k)  # fell behind (loaded machine): do not catch up
            else:
                time.sleep(0)  # let request threads take the GIL

    def _trace_sample(self) -> None:
        assert self.trace is not None
        q = self.sim.plant.q_rad
        frames = {"tcp": as_list(self._world_tcp(q))}
        for o in self.workcell.objects.values():
            frames[o.name] = as_list(o.T_world_obj)
        self.trace.sample(
            self.sim.t_s,
            [float(v) for v in q],
            [float(v) for v in self.sim.plant.qd_rad_s],
            frames,
            self.label,
        )

    def _supervise(self) -> None:
        m = self._motion
        sim = self.sim
        if m is None or m.state not in ("moving", "settling"):
            return
        q = sim.plant.q_rad
        if sim.faults.joint_limit.any():
            j = int(np.flatnonzero(sim.faults.joint_limit)[0])
            self._fault(m, f"joint {j} hit its limit")
            return
        if m.state == "moving":
            lag = np.abs(q - sim.last_reference.q_rad)
            if lag.max() > TRACKING_LIMIT_RAD:
                j = int(np.argmax(lag))
                why = " (stalled)" if sim.faults.stalled[j] else ""
                self._fault(m, f"tracking error {lag[j]:.3f} rad on joint {j}{why}")
                return
            if sim.motion_done:
                m.state = "settling"
                m.settle_until_s = sim.t_s + SETTLE_TIMEOUT_S
        if m.state == "settling":
            close = np.abs(q - m.goal_q).max() < SETTLE_Q_RAD
            slow = np.abs(sim.plant.qd_rad_s).max() < SETTLE_QD_RAD_S
            if (close and slow) or sim.t_s >= m.settle_until_s:
                m.state = "done"
                self._frame_dirty = True  # the viewer gets the final pose

    def _fault(self, m: Motion, why: str) -> None:
        self.sim.abort()
        m.state = "fault"
        m.fault = why
        self._frame_dirty = True

    def _frame(self, force: bool = False) -> SceneState | None:
        if self.viewer is None:
            return None
        t = self.sim.t_s
        if not force and t - self._last_frame_t < FRAME_PERIOD_S - 1e-9:
            return None
        self._last_frame_t = t
        self._frame_dirty = False
        return self.scene_state()

    def scene_state(self) -> SceneState:
        """What the viewer draws, from the current simulation state."""
        wc = self.workcell
        frames = wc.T_world_base @ link_frames(self.sim.model, self.sim.plant.q_rad)
        targets = {"place": self.layout.place_pose()}
        if self.located is not None:
            targets["located"] = np.array(self.located["T_world_tcp"])
        return SceneState(
            t_s=self.sim.t_s,
            T_world_links=frames,
            d_m=tuple(float(v) for v in self.sim.model.d_m),
            a_m=tuple(float(v) for v in self.sim.model.a_m),
            T_world_tcp=frames[-1] @ wc.T_ee_tcp,
            gripper_width_m=wc.gripper.width_m,
            objects=tuple((o.name, o.T_world_obj.copy(), o.size_m) for o in wc.objects.values()),
            table=(wc.table.height_m, wc.table.x_range_m, wc.table.y_range_m),
            targets=targets,
            label=self.label,
        )

    # -- requests ----------------------------------------------------------------------
    def handle(self, op: str, args: protocol.JsonObject) -> protocol.Result:
        """Serve one request (``op`` and ``args`` as checked by :mod:`protocol`).

        Raises:
            RobotSimError: A refused request, naming the argument and the problem.
        """
        fn = getattr(self, f"op_{op}")
        return fn(**args)

    def op_ping(self) -> protocol.PingResult:
        return {"version": protocol.PROTOCOL_VERSION, "pid": os.getpid()}

    def op_state(self) -> protocol.StateResult:
        with self.cond:
            sim, wc, m = self.sim, self.workcell, self._motion
            faults = sim.faults
            return {
                "t_s": sim.t_s,
                "q_rad": [float(v) for v in sim.plant.q_rad],
                "qd_rad_s": [float(v) for v in sim.plant.qd_rad_s],
                "home_q_rad": [float(v) for v in self.home_q],
                "T_world_tcp": as_list(self._world_tcp(sim.plant.q_rad)),
                "gripper": {"width_m": wc.gripper.width_m, "held": wc.gripper.held},
                "objects": {
                    o.name: {"T_world_obj": as_list(o.T_world_obj), "size_m": list(o.size_m)}
                    for o in wc.objects.values()
                },
                "place_T_world_tcp": as_list(self.layout.place_pose()),
                "object_z_m": self.layout.object_z_m,
                "located": self.located,
                "label": self.label,
                "motion": None
                if m is None
                else {"id": m.ident, "state": m.state, "fault": m.fault},
                "motion_done": sim.motion_done,
                "faults": {
                    "stalled": [int(j) for j in np.flatnonzero(faults.stalled)],
                    "joint_limit": [int(j) for j in np.flatnonzero(faults.joint_limit)],
                    "torque_saturated": [int(j) for j in np.flatnonzero(faults.torque_saturated)],
                    "camera_blind": self.camera.blind,
                },
                "underruns": sim.counters.underruns,
                "frames_sent": self.frames_sent,
            }

    def _new_motion(self, goal_q: np.ndarray) -> Motion:
        self._motions += 1
        self.sim.faults.clear()
        m = Motion(self._motions, goal_q.copy(), t_start_s=self.sim.t_s)
        self._motion = m
        self.cond.notify_all()
        return m

    def _start_q(self) -> np.ndarray:
        # A new motion queued behind a running one starts at its goal.
        m = self._motion
        if m is not None and m.state == "moving":
            return m.goal_q
        self.sim.abort()  # drop any leftover, start from where the arm is
        return self.sim.plant.q_rad.copy()

    def op_move_joints(self, q_rad: Any, duration_s: Any) -> protocol.MotionQueued:
        dur = protocol.number("move_joints", "duration_s", duration_s, lo=0.01, hi=120)
        with self.cond:
            q = self.sim.model.check_q(q_rad, "move_joints.q_rad")
            if not self.sim.model.within_limits(q):
                bad = np.flatnonzero(
                    (q < self.sim.model.qlim_rad[:, 0]) | (q > self.sim.model.qlim_rad[:, 1])
                )
                raise RobotSimError(
                    "move_joints.q_rad", f"joint {int(bad[0])} goal lies outside its limits"
                )
            self._start_q()
            self.sim.move_joints(q, dur)
            m = self._new_motion(q)
            return {"motion": m.ident, "duration_s": dur}

    def op_move_pose(self, T_world_tcp: Any, duration_s: Any) -> protocol.MotionQueued:
        T = protocol.pose("move_pose", "T_world_tcp", T_world_tcp)
        dur = protocol.number("move_pose", "duration_s", duration_s, lo=0.01, hi=120)
        with self.cond:
            q0 = self._start_q()
            q = nearest_ik(self.sim.model, self._base_ee(T), q0)
            if q is None:
                raise RobotSimError(
                    "move_pose.T_world_tcp", "pose is unreachable within the joint limits"
                )
            self.sim.move_joints(q, dur)
            m = self._new_motion(q)
            return {"motion": m.ident, "duration_s": dur, "goal_q_rad": [float(v) for v in q]}

    def op_move_line(self, T_world_tcp: Any, duration_s: Any) -> protocol.MotionQueued:
        T = protocol.pose("move_line", "T_world_tcp", T_world_tcp)
        dur = protocol.number("move_line", "duration_s", duration_s, lo=0.01, hi=120)
        with self.cond:
            self._start_q()
            try:
                traj = self.sim.move_line(self._base_ee(T), dur)
            except RobotSimError as err:
                raise RobotSimError("move_line.T_world_tcp", err.problem) from None
            m = self._new_motion(traj.q[-1])
            return {"motion": m.ident, "duration_s": dur}

    def op_wait(self, timeout_s: Any = 30.0) -> protocol.WaitResult:
        timeout = protocol.number("wait", "timeout_s", timeout_s, lo=0, hi=3600)
        with self.cond:
            m = self._motion
            if m is None:
                return {"state": "done", "fault": None, "t_s": self.sim.t_s, "timeout": False}
            deadline = self.sim.t_s + timeout
            self._timers.append(deadline)
            self.cond.notify_all()
            try:
                while (
                    m.state in ("moving", "settling")
                    and self.sim.t_s < deadline
                    and not self._stopping
                ):
                    self.cond.wait(0.5)
            finally:
                self._timers.remove(deadline)
            q = self.sim.plant.q_rad
            err_m = float(
                np.linalg.norm(self._world_tcp(q)[:3, 3] - self._world_tcp(m.goal_q)[:3, 3])
            )
            return {
                "motion": m.ident,
                "state": m.state,
                "fault": m.fault,
                "timeout": m.state in ("moving", "settling"),
                "t_s": self.sim.t_s,
                "elapsed_s": self.sim.t_s - m.t_start_s,
                "tcp_error_m": err_m,
                "q_error_rad": float(np.abs(q - m.goal_q).max()),
            }

    def op_wait_sim(self, duration_s: Any) -> protocol.TimeResult:
        dur = protocol.number("wait_sim", "duration_s", duration_s, lo=0, hi=600)
        with self.cond:
            self._sleep_sim(dur)
            return {"t_s": self.sim.t_s}

    def _sleep_sim(self, dur: float) -> None:
        # Caller holds the lock; simulated time advances by dur (the sim thread
        # keeps stepping while a timer is pending).
        deadline = self.sim.t_s + dur
        self._timers.append(deadline)
        self.cond.notify_all()
        try:
            while self.sim.t_s < deadline - 1e-9 and not self._stopping:
                self.cond.wait(0.5)
        finally:
            self._timers.remove(deadline)

    def op_abort(self) -> protocol.AbortResult:
        with self.cond:
            self.sim.abort()
            m = self._motion
            if m is not None and m.state in ("moving", "settling"):
                m.state = "aborted"
                m.fault = "aborted"
            self.cond.notify_all()
            return {"q_rad": [float(v) for v in self.sim.plant.q_rad]}

    def op_gripper(self, close: Any) -> protocol.GripperResult:
        if not isinstance(close, bool):
            raise RobotSimError("gripper.close", f"must be true or false, got {close!r}")
        with self.cond:
            if close:
                name = self.sim.close_gripper()
                T_tcp_obj = self.workcell.gripper.T_tcp_obj
                offset = None if T_tcp_obj is None else float(np.linalg.norm(T_tcp_obj[:3, 3]))
            else:
                name = self.sim.open_gripper()
                offset = None
            self._frame_dirty = True
            self._sleep_sim(0.3)  # jaw travel
            return {
                "held": self.workcell.gripper.held,
                "object": name,
                "width_m": self.workcell.gripper.width_m,
                "offset_m": offset,
            }

    def op_locate(self, pictures: Any) -> protocol.LocateResult:
        n = protocol.number("locate", "pictures", pictures, lo=1, hi=256)
        if not float(n).is_integer():
            raise RobotSimError("locate.pictures", f"must be an integer, got {pictures!r}")
        alg = LocateAlgorithm(f"locate_avg{int(n)}", int(n), self.layout.locate_tolerance_m)
        with self.cond:
            obj = self.workcell.objects[OBJECT_NAME]
            res = alg.locate(self.camera, obj.position_m[:2])
            self._sleep_sim(res.duration_s)
            if res.success:
                x, y = (float(v) for v in res.estimate_xy_m)
                self.located = {
                    "xy_m": [x, y],
                    "T_world_tcp": as_list(grasp_pose(x, y, self.layout.object_z_m)),
                }
            else:
                self.located = None
            self._frame_dirty = True
            return {
                "success": res.success,
                "reason": res.reason,
                "estimate_xy_m": None
                if res.estimate_xy_m is None
                else [float(v) for v in res.estimate_xy_m],
                "error_m": None if math.isinf(res.error_m) else res.error_m,
                "cost": res.cost,
                "duration_s": res.duration_s,
                "reliability": expected_reliability(
                    int(n), self.camera.sigma_m, self.layout.locate_tolerance_m
                ),
            }

    def op_fault(self, kind: Any, joint: Any = None) -> protocol.FaultResult:
        if kind not in protocol.FAULT_KINDS:
            raise RobotSimError("fault.kind", f"{kind!r} is not one of {protocol.FAULT_KINDS}")
        with self.cond:
            if kind == "stall_joint":
                if isinstance(joint, bool) or not isinstance(joint, int) or not 0 <= joint < 6:
                    raise RobotSimError("fault.joint", f"must be a joint index 0..5, got {joint!r}")
                self.sim.stall_joint(joint, True)
            elif kind == "blind_camera":
                self.camera.blind = True
            else:
                for j in range(self.sim.model.n):
                    self.sim.stall_joint(j, False)
                self.camera.blind = False
                self.sim.faults.clear()
            return {
                "stalled": [int(j) for j in np.flatnonzero(self.sim.faults.stalled)],
                "camera_blind": self.camera.blind,
            }

    def op_reset_workcell(self, seed: Any = None) -> protocol.ResetResult:
        with self.cond:
            self._resets += 1
            if seed is None:
                s = self.seed * 1000 + self._resets
            elif isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
                raise RobotSimError(
                    "reset_workcell.seed", f"must be a non-negative integer, got {seed!r}"
                )
            else:
                s = seed
            self.workcell.open_gripper()
            self.workcell.objects[OBJECT_NAME].T_world_obj = self.layout.object_pose(s)
            self.located = None
            self.label = "idle"
            self._frame_dirty = True
            self.cond.notify_all()
            return {"seed": s, "T_world_obj": as_list(self.layout.object_pose(s))}

    def op_set_label(self, text: Any) -> protocol.LabelResult:
        if not isinstance(text, str) or len(text) > 200:
            raise RobotSimError("set_label.text", "must be a string of at most 200 characters")
        with self.cond:
            self.label = text
            self._frame_dirty = True
            self.cond.notify_all()
            return {"label": text}


# -- the socket server ------------------------------------------------------------------


class _Handler(socketserver.StreamRequestHandler):
    server: _Server

    def handle(self) -> None:
        while True:
            try:
                line = self.rfile.readline(protocol.MAX_LINE_BYTES + 1)
            except OSError:
                return
            if not line:
                return
            if len(line) > protocol.MAX_LINE_BYTES:
                self._send(protocol.reply_error("request", "line too long"))
                return
            if not line.strip():
                continue
            try:
                op, args = protocol.parse_request(line)
                out = protocol.reply_ok(self.server.driver.handle(op, args))
            except RobotSimError as err:
                out = protocol.reply_error(err.element, err.problem)
            except TypeError as err:
                out = protocol.reply_error("request", f"bad arguments: {err}")
            if not self._send(out):
                return

    def _send(self, data: bytes) -> bool:
        try:
            self.wfile.write(data)
            self.wfile.flush()
            return True
        except OSError:
            return False


class _Server(socketserver.ThreadingMixIn, socketserver.UnixStreamServer):
    daemon_threads = True
    driver: PumaDriver


def claim_socket(path: str) -> None:
    """Make ``path`` free for binding: remove a stale socket, refuse a live one.

    Raises:
        RobotSimError: Another driver answers at ``path``, the path is not a
            socket, or it is too long for a Unix socket address.
    """
    if len(os.fsencode(path)) > 100:
        raise RobotSimError("--socket", f"path is too long for a Unix socket ({len(path)} > 100)")
    if not os.path.lexists(path):
        return
    import stat

    if not stat.S_ISSOCK(os.lstat(path).st_mode):
        raise RobotSimError("--socket", f"{path} exists and is not a socket")
    probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        probe.connect(path)
    except OSError:
        os.unlink(path)  # stale: left behind by a killed driver
        return
    finally:
        probe.close()
    raise RobotSimError("--socket", f"a puma driver is already running at {path}")


def serve(driver: PumaDriver, path: str) -> _Server:
    """Bind the socket and serve requests in a background thread."""
    claim_socket(path)
    server = _Server(path, _Handler)
    server.driver = driver
    threading.Thread(target=server.serve_forever, name="puma-rsi", daemon=True).start()
    return server


def _parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(
        prog="python -m robot_sim.driver", description="The simulated Puma 560 driver process."
    )
    ap.add_argument("--socket", required=True, help="Unix socket path the RSI connects to")
    ap.add_argument("--viser-host", default="127.0.0.1")
    ap.add_argument("--viser-port", type=int, default=8080)
    ap.add_argument("--no-viewer", action="store_true", help="no viser scene")
    ap.add_argument(
        "--realtime-factor",
        type=float,
        default=None,
        help="simulated seconds per wall second (0 = as fast as possible; default "
        f"${REALTIME_FACTOR_ENV} or 1)",
    )
    ap.add_argument(
        "--seed",
        type=int,
        default=None,
        help=f"seeds the camera noise and the object poses (default ${SEED_ENV} or 0)",
    )
    ap.add_argument(
        "--trace",
        metavar="FILE",
        help="append joint states and task frames at the driver's rate (JSON lines; "
        "rtm run --mcap --robot-trace FILE, the service's MCAP export)",
    )
    return ap.parse_args(argv)


def _from_env(name: str, kind: type, default: str, what: str) -> Any:
    """An option's default from the environment (set by ``rtm serve``)."""
    try:
        return kind(os.environ.get(name, default))
    except ValueError:
        raise ValueError(f"${name} must be {what}") from None


def main(argv: list[str] | None = None) -> int:
    """Entry point; exit 0 on SIGTERM/SIGINT, 2 on bad arguments."""
    args = _parse_args(argv)
    try:
        if args.realtime_factor is None:
            args.realtime_factor = _from_env(REALTIME_FACTOR_ENV, float, "1", "a number >= 0")
        if args.seed is None:
            args.seed = _from_env(SEED_ENV, int, "0", "a non-negative integer")
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if args.seed < 0:
        print("error: --seed must be >= 0", file=sys.stderr)
        return 2
    if not (math.isfinite(args.realtime_factor) and args.realtime_factor >= 0):
        print("error: --realtime-factor must be >= 0", file=sys.stderr)
        return 2
    if not 0 <= args.viser_port <= 65535:
        print("error: --viser-port must be 0..65535", file=sys.stderr)
        return 2
    try:
        claim_socket(args.socket)
    except RobotSimError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    viewer: SceneViewer | None = None
    where = "no viewer"
    if not args.no_viewer:
        from robot_sim.viewer.viser_viewer import ViserViewer

        try:
            viewer = ViserViewer(args.viser_host, args.viser_port)
        except OSError as err:
            print(f"error: viser port {args.viser_port}: {err.strerror}", file=sys.stderr)
            return 2
        where = f"viewer http://{args.viser_host}:{viewer.port}/"
    trace = TraceWriter(args.trace) if args.trace else None
    driver = PumaDriver(
        seed=args.seed, realtime_factor=args.realtime_factor, viewer=viewer, trace=trace
    )
    driver.start()
    try:
        server = serve(driver, args.socket)
    except (RobotSimError, OSError) as err:
        driver.stop()
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"puma driver ready on {args.socket} ({where})", flush=True)
    try:
        while not stop.wait(0.2):
            pass
    finally:
        server.shutdown()
        server.server_close()
        with contextlib.suppress(FileNotFoundError):
            os.unlink(args.socket)
        driver.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The 1 kHz simulation of the Puma Linux Driver (paper section IV.A, Fig. 3).

One :meth:`Simulation.step` is one sampling period of the driver:

1. the RSI-side producer tops up the ring buffer with pending trajectory
   samples (never overwriting unread ones),
2. the USP reads one reference (or holds the last one on underrun),
3. the joint controllers compute the torque command from the measured
   state,
4. the plant clamps the command to the motor limits and integrates the
   dynamics over the period.

Pacing uses an injected :class:`Clock`: with ``realtime_factor=None`` the
simulation runs as fast as it can (tests); with a factor r > 0 it sleeps so
that simulated time advances r times faster than the clock (1.0 = wall
clock, for the demo driver).
"""

from __future__ import annotations

import collections
import math
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from robot_sim.controller import JointControllers, default_gains
from robot_sim.errors import RobotSimError
from robot_sim.kinematics import fkine
from robot_sim.model import SerialModel
from robot_sim.plant import Plant, PlantFaults
from robot_sim.puma560 import puma560_model
from robot_sim.ringbuffer import ReadStatus, RingBuffer
from robot_sim.trajectory import JointQuintic, Reference, SampledTrajectory, cartesian_line
from robot_sim.workcell import Workcell


class Clock(Protocol):
    """Time source used for pacing."""

    def now(self) -> float:
        """Seconds on a monotonic scale."""
        ...

    def sleep(self, seconds: float) -> None:
        """Wait for the given time."""
        ...


class WallClock:
    """The process's monotonic clock."""

    def now(self) -> float:
        """``time.monotonic()``."""
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        """``time.sleep``."""
        if seconds > 0:
            time.sleep(seconds)


class ManualClock:
    """A clock that only moves when slept on (deterministic tests)."""

    def __init__(self, t0_s: float = 0.0) -> None:
        self.t_s = t0_s

    def now(self) -> float:
        """Current manual time."""
        return self.t_s

    def sleep(self, seconds: float) -> None:
        """Advance the manual time."""
        if seconds > 0:
            self.t_s += seconds


@dataclass
class StepCounters:
    """Counts over the life of the simulation.

    Attributes:
        steps: Control periods run.
        underruns: Periods in which the controllers found no reference.
        idle_periods: Periods holding the final point of a finished motion.
    """

    steps: int = 0
    underruns: int = 0
    idle_periods: int = 0


class Simulation:
    """Driver-structured simulation of the Puma at dt = 1 ms.

    Args:
        model: The arm (default: the Puma 560).
        q0_rad: Initial configuration (default: the model's "qz" pose).
        dt_s: Sampling period of the controllers.
        controllers: Joint controllers (default: :func:`default_gains`, gravity
            feedforward on).
        plant: The simulated arm (default: semi-implicit Euler, 1 sub-step).
        fast_dynamics: Kernel of the default plant: True (the default) for
            the compiled :mod:`robot_sim.dynamics_fast`, False for the numpy
            reference. A given ``plant`` carries its own choice, so passing
            both is an error unless they agree.
        ring_capacity: Ring buffer size in samples (default 0.5 s).
        realtime_factor: None to run unpaced, else simulated seconds per
            clock second.
        clock: Time source for pacing (default :class:`WallClock`).
        workcell: Optional workcell; an object held by its gripper follows
            the end effector every period.
    """

    def __init__(
        self,
        model: SerialModel | None = None,
        *,
        q0_rad: Any | None = None,
        dt_s: float = 1e-3,
        controllers: JointControllers | None = None,
        plant: Plant | None = None,
        ring_capacity: int = 500,
        realtime_factor: float | None = None,
        clock: Clock | None = None,
        workcell: Workcell | None = None,
        fast_dynamics: bool | None = None,
    ) -> None:
        self.model = model if model is not None else puma560_model()
        if not (dt_s > 0 and math.isfinite(dt_s)):
            raise RobotSimError("dt_s", f"must be a positive finite period, got {dt_s!r}")
        if realtime_factor is not None and not (
            realtime_factor > 0 and math.isfinite(realtime_factor)
        ):
            raise RobotSimError(
                "realtime_factor", f"must be positive or None, got {realtime_factor!r}"
            )
        self.dt_s = float(dt_s)
        q0 = self.model.poses.get("qz", np.zeros(self.model.n)) if q0_rad is None else q0_rad
        if plant is None:
            fast = True if fast_dynamics is None else bool(fast_dynamics)
            plant = Plant(self.model, q0, fast_dynamics=fast)
        elif fast_dynamics is not None and bool(fast_dynamics) != plant.fast_dynamics:
            raise RobotSimError(
                "fast_dynamics", "disagrees with the given plant's fast_dynamics; set it there"
            )
        self.plant = plant
        self.controllers = (
            controllers
            if controllers is not None
            else JointControllers(self.model, default_gains(self.model), dt_s=self.dt_s)
        )
        self.ring = RingBuffer(self.model.n, ring_capacity, q_hold_rad=self.plant.q_rad)
        self.realtime_factor = realtime_factor
        self.clock: Clock = clock if clock is not None else WallClock()
        self.workcell = workcell
        self.counters = StepCounters()
        self.last_read_status = ReadStatus.IDLE
        self.last_reference = Reference(
            self.plant.q_rad.copy(), np.zeros(self.model.n), np.zeros(self.model.n), True
        )
        self._pending: collections.deque[Iterator[Reference]] = collections.deque()
        self._carry: Reference | None = None
        self._goal = self.plant.q_rad.copy()
        self._k = 0  # integer step count: t = k dt without float drift
        self._pace_origin: tuple[float, int, float] | None = None

    # -- time ---------------------------------------------------------------
    @property
    def t_s(self) -> float:
        """Simulated time."""
        return self._k * self.dt_s

    @property
    def q_rad(self) -> np.ndarray:
        """Measured joint positions."""
        return self.plant.q_rad.copy()

    @property
    def qd_rad_s(self) -> np.ndarray:
        """Measured joint velocities."""
        return self.plant.qd_rad_s.copy()

    @property
    def faults(self) -> PlantFaults:
        """Latched plant faults (joint limits, torque saturation, stalls)."""
        return self.plant.faults

    def T_base_ee(self) -> np.ndarray:
        """Current end pose from the measured joints."""
        return fkine(self.model, self.plant.q_rad)

    def close_gripper(self) -> str | None:
        """Close the workcell gripper at the current pose; the grasped object's name."""
        if self.workcell is None:
            raise RobotSimError("workcell", "this simulation has no workcell")
        return self.workcell.close_gripper(self.T_base_ee())

    def open_gripper(self) -> str | None:
        """Open the workcell gripper; the released object's name."""
        if self.workcell is None:
            raise RobotSimError("workcell", "this simulation has no workcell")
        return self.workcell.open_gripper()

    def stall_joint(self, j: int, stalled: bool = True) -> None:
        """Fault switch "stall joint j" (0-based) of the plant."""
        self.plant.stall_joint(j, stalled)

    # -- motions (the RSI side) -------------------------------------------------
    def submit(self, samples: Iterable[Reference]) -> None:
        """Queue a stream of references; it is fed to the ring buffer in order."""
        self._pending.append(iter(samples))

    def move_joints(self, q_goal_rad: Any, duration_s: float) -> JointQuintic:
        """Queue a joint-space quintic from the last queued goal to ``q_goal_rad``."""
        q_goal = self.model.check_q(q_goal_rad, "q_goal_rad")
        if not self.model.within_limits(q_goal):
            raise RobotSimError("q_goal_rad", "goal lies outside the joint limits")
        traj = JointQuintic(self._goal, q_goal, duration_s)
        self.submit(traj.samples(self.dt_s))
        self._goal = q_goal.copy()
        return traj

    def move_line(self, T_goal_base_ee: Any, duration_s: float) -> SampledTrajectory:
        """Queue a Cartesian straight line from the pose of the last queued goal."""
        T0 = fkine(self.model, self._goal)
        q = cartesian_line(
            self.model, T0, T_goal_base_ee, duration_s, self.dt_s, q_start_rad=self._goal
        )
        traj = SampledTrajectory(q, self.dt_s)
        self.submit(traj.samples())
        self._goal = q[-1].copy()
        return traj

    @property
    def motion_done(self) -> bool:
        """True when nothing is queued, buffered or being tracked."""
        return not self._pending and self._carry is None and len(self.ring) == 0

    def abort(self) -> None:
        """Drop queued and buffered references; hold the current position."""
        self._pending.clear()
        self._carry = None
        self.ring.clear(q_hold_rad=self.plant.q_rad)
        self._goal = self.plant.q_rad.copy()

    def _feed(self) -> None:
        while self.ring.free > 0:
            if self._carry is None:
                if not self._pending:
                    return
                nxt = next(self._pending[0], None)
                if nxt is None:
                    self._pending.popleft()
                    continue
                self._carry = nxt
            self.ring.write(self._carry)
            self._carry = None

    # -- stepping -------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Run n control periods (paced when ``realtime_factor`` is set)."""
        if int(n) != n or n < 0:
            raise RobotSimError("n", f"must be a non-negative integer, got {n!r}")
        if self.realtime_factor is not None and (
            self._pace_origin is None or self._pace_origin[2] != self.realtime_factor
        ):
            # Pacing restarts from now: step k is due (k - k0) dt / r later.
            self._pace_origin = (self.clock.now(), self._k, self.realtime_factor)
        for _ in range(int(n)):
            self._feed()
            ref, status = self.ring.read()
            self.last_read_status = status
            self.last_reference = ref
            if status is ReadStatus.UNDERRUN:
                self.counters.underruns += 1
            elif status is ReadStatus.IDLE:
                self.counters.idle_periods += 1
            plant = self.plant
            # One evaluation of the dynamics terms per period serves both the
            # gravity feedforward and the first integration step.
            terms = plant.terms()
            tau = self.controllers.command(plant.q_rad, plant.qd_rad_s, ref, terms.g)
            plant.advance(tau, self.dt_s, terms)
            if self.workcell is not None and self.workcell.gripper.held is not None:
                self.workcell.update(fkine(self.model, plant.q_rad))
            self._k += 1
            self.counters.steps += 1
            if self.realtime_factor is not None:
                self._pace()

    def run_until(self, t_s: float) -> None:
        """Step until the simulated time reaches ``t_s`` (rounded to a period)."""
        if not math.isfinite(t_s):
            raise RobotSimError("t_s", "must be finite")
        target = round(t_s / self.dt_s)
        if target > self._k:
            self.step(target - self._k)

    def _pace(self) -> None:
        assert self._pace_origin is not None
        wall0, k0, factor = self._pace_origin
        now = self.clock.now()
        due = wall0 + (self._k - k0) * self.dt_s / factor
        if due > now:
            self.clock.sleep(due - now)

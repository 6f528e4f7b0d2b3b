"""The RSI: the library applications use to talk to the Puma driver (paper Fig. 3).

Each call opens a connection to the driver's Unix socket, sends one JSON
request line and reads one reply line (:mod:`robot_sim.protocol`). One
connection per call keeps the client stateless: a cancelled primitive
action can stop the robot from its signal handler while another call of
the same process is still waiting on the socket.

Example (a driver must be running)::

    rsi = Rsi("/tmp/puma.sock")          # or Rsi() with RTM_PUMA_SOCKET set
    rsi.move_pose(grasp_pose(0.5, -0.2, 0.41), duration_s=1.2)
    result = rsi.wait(timeout_s=5)       # {"state": "done", "fault": None, ...}

Command line (fault injection and inspection for demos)::

    python -m robot_sim.rsi --socket /tmp/puma.sock state
    python -m robot_sim.rsi fault stall_joint 0 | fault blind_camera | fault clear
    python -m robot_sim.rsi reset [SEED]
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import sys
from typing import Any, cast

import numpy as np

from robot_sim import protocol
from robot_sim.errors import RobotSimError
from robot_sim.protocol import as_list, grasp_pose

ENV_SOCKET = "RTM_PUMA_SOCKET"
"""Environment variable naming the driver's socket."""

__all__ = ["ENV_SOCKET", "Rsi", "RsiError", "grasp_pose"]


class RsiError(RobotSimError):
    """The driver is unreachable or refused a request (element and problem)."""


class Rsi:
    """Client of the Puma driver.

    Args:
        socket_path: The driver's Unix socket (default: ``$RTM_PUMA_SOCKET``).
        timeout_s: Wall-clock limit of a call that does not wait on motion.

    Raises:
        RsiError: No path given and ``RTM_PUMA_SOCKET`` is not set.
    """

    def __init__(self, socket_path: str | None = None, timeout_s: float = 30.0) -> None:
        path = socket_path if socket_path is not None else os.environ.get(ENV_SOCKET)
        if not path:
            raise RsiError(
                ENV_SOCKET,
                "not set and no socket path given: start the driver with "
                "python -m robot_sim.driver --socket PATH and set RTM_PUMA_SOCKET=PATH",
            )
        self.socket_path = path
        self.timeout_s = timeout_s

    def _not_running(self) -> RsiError:
        p = self.socket_path
        return RsiError(
            f"puma driver not running at {p}",
            f"start it with python -m robot_sim.driver --socket {p}",
        )

    def call(self, op: str, wait: bool = False, **args: Any) -> protocol.JsonObject:
        """Send one request and return the driver's result.

        Args:
            op: Operation (see :data:`robot_sim.protocol.OPS`).
            wait: The call waits on simulated time (no wall-clock limit).
            **args: Its arguments.

        Raises:
            RsiError: Driver not running, connection lost, or request refused.
        """
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            try:
                sock.connect(self.socket_path)
            except (FileNotFoundError, ConnectionRefusedError):
                raise self._not_running() from None
            except OSError as err:
                raise RsiError(
                    f"puma driver socket {self.socket_path}", err.strerror or str(err)
                ) from None
            sock.settimeout(None if wait else self.timeout_s)
            try:
                sock.sendall(protocol.request(op, **args))
                with sock.makefile("rb") as f:
                    line = f.readline(protocol.MAX_LINE_BYTES)
            except TimeoutError:
                raise RsiError(
                    f"puma driver at {self.socket_path}",
                    f"no answer to {op} in {self.timeout_s:g} s",
                ) from None
            except OSError as err:
                raise RsiError(
                    f"puma driver at {self.socket_path}", f"connection lost: {err}"
                ) from None
        finally:
            sock.close()
        if not line:
            raise RsiError(
                f"puma driver at {self.socket_path}",
                f"closed the connection during {op} (stopped?)",
            )
        try:
            return protocol.parse_reply(line)
        except RobotSimError as err:
            raise RsiError(err.element, err.problem) from None

    # -- the RSI calls ------------------------------------------------------------------
    def ping(self) -> protocol.PingResult:
        """Protocol version and driver pid."""
        return cast(protocol.PingResult, self.call("ping"))

    def state(self) -> protocol.StateResult:
        """Joints, gripper, objects, faults, simulated time, current label."""
        return cast(protocol.StateResult, self.call("state"))

    def move_joints(self, q_rad: Any, duration_s: float) -> protocol.MotionQueued:
        """Queue a joint-space quintic to ``q_rad`` (fills the driver's ring buffer)."""
        result = self.call("move_joints", q_rad=[float(v) for v in q_rad], duration_s=duration_s)
        return cast(protocol.MotionQueued, result)

    def move_pose(self, T_world_tcp: Any, duration_s: float) -> protocol.MotionQueued:
        """Queue a joint-space move to the IK solution of a TCP pose nearest the arm."""
        T = as_list(np.asarray(T_world_tcp))
        return cast(
            protocol.MotionQueued, self.call("move_pose", T_world_tcp=T, duration_s=duration_s)
        )

    def move_line(self, T_world_tcp: Any, duration_s: float) -> protocol.MotionQueued:
        """Queue a Cartesian straight line of the TCP."""
        T = as_list(np.asarray(T_world_tcp))
        return cast(
            protocol.MotionQueued, self.call("move_line", T_world_tcp=T, duration_s=duration_s)
        )

    def wait(self, timeout_s: float = 30.0) -> protocol.WaitResult:
        """Wait (simulated time) until the last motion is done, faulted or aborted."""
        return cast(protocol.WaitResult, self.call("wait", wait=True, timeout_s=timeout_s))

    def wait_sim(self, duration_s: float) -> protocol.TimeResult:
        """Let ``duration_s`` of simulated time pass."""
        return cast(protocol.TimeResult, self.call("wait_sim", wait=True, duration_s=duration_s))

    def abort(self) -> protocol.AbortResult:
        """Stop: drop queued references and hold the current position."""
        return cast(protocol.AbortResult, self.call("abort"))

    def gripper(self, close: bool) -> protocol.GripperResult:
        """Close (grasp within tolerance) or open (release) the jaws."""
        return cast(protocol.GripperResult, self.call("gripper", wait=True, close=bool(close)))

    def locate(self, pictures: int) -> protocol.LocateResult:
        """Locate the object by averaging ``pictures`` camera pictures."""
        return cast(protocol.LocateResult, self.call("locate", wait=True, pictures=int(pictures)))

    def fault(self, kind: str, joint: int | None = None) -> protocol.FaultResult:
        """Fault switch: ``stall_joint`` (0-based joint), ``blind_camera`` or ``clear``."""
        return cast(protocol.FaultResult, self.call("fault", kind=kind, joint=joint))

    def reset_workcell(self, seed: int | None = None) -> protocol.ResetResult:
        """Object back on the table (pose drawn from ``seed``), gripper open."""
        return cast(protocol.ResetResult, self.call("reset_workcell", seed=seed))

    def set_label(self, text: str) -> protocol.LabelResult:
        """The primitive action shown in the scene."""
        return cast(protocol.LabelResult, self.call("set_label", text=text))


def main(argv: list[str] | None = None) -> int:
    """``python -m robot_sim.rsi [--socket P] state|fault KIND [J]|reset [SEED]|label TEXT``."""
    ap = argparse.ArgumentParser(prog="python -m robot_sim.rsi")
    ap.add_argument("--socket", default=None, help=f"driver socket (default ${ENV_SOCKET})")
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("state")
    f = sub.add_parser("fault")
    f.add_argument("kind", choices=protocol.FAULT_KINDS)
    f.add_argument("joint", nargs="?", type=int, default=None)
    r = sub.add_parser("reset")
    r.add_argument("seed", nargs="?", type=int, default=None)
    lab = sub.add_parser("label")
    lab.add_argument("text")
    a = ap.parse_args(argv)
    try:
        rsi = Rsi(a.socket)
        if a.cmd == "state":
            out = rsi.state()
        elif a.cmd == "fault":
            out = rsi.fault(a.kind, a.joint)
        elif a.cmd == "reset":
            out = rsi.reset_workcell(a.seed)
        else:
            out = rsi.set_label(a.text)
    except RsiError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

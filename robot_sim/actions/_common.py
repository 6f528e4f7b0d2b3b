"""Plumbing shared by the primitive actions: reporting, cancellation, motions.

Status words and exit codes follow the task server's ``exit_codes``
(0 success, 1 failure, 2 error; docs/taskserver-protocol.md).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import sys
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from robot_sim.protocol import WaitResult
from robot_sim.rsi import Rsi, RsiError

EXIT_CODES = {"success": 0, "failure": 1, "error": 2}
EXIT_CANCELLED = 143  # 128 + SIGTERM


class Cancelled(Exception):
    """Raised in the main thread by SIGTERM/SIGINT."""


class Report:
    """JSON lines on stdout for the task server's Wait Execution."""

    def __init__(self) -> None:
        self.events: list[str] = []

    @staticmethod
    def _say(obj: Mapping[str, object]) -> None:
        sys.stdout.write(json.dumps(obj) + "\n")
        sys.stdout.flush()

    def event(self, name: str) -> None:
        """Report an event of the net's interpretation."""
        self.events.append(name)
        self._say({"event": name})

    def progress(self, fraction: float, message: str) -> None:
        """Report progress (0..1) with a message."""
        self._say({"progress": round(float(fraction), 3), "message": message})

    def finish(self, status: str, cost: float | None, message: str | None = None) -> int:
        """Report the end; the message (why, for failure and error) goes to stderr."""
        line: dict[str, object] = {"status": status}
        if cost is not None:
            line["cost"] = round(max(float(cost), 0.0), 6)
        if message:
            print(message, file=sys.stderr, flush=True)
        self._say(line)
        return EXIT_CODES[status]


def parser(name: str, doc: str) -> argparse.ArgumentParser:
    """Argument parser with the options every action takes."""
    ap = argparse.ArgumentParser(prog=f"python -m robot_sim.actions.{name}", description=doc)
    ap.add_argument("--socket", default=None, help="driver socket (default $RTM_PUMA_SOCKET)")
    ap.add_argument(
        "--timeout-s",
        type=float,
        default=None,
        help="simulated seconds a motion may take beyond its duration (default 3)",
    )
    return ap


def _raise_cancelled(signum: int, frame: Any) -> None:
    raise Cancelled(signal.Signals(signum).name)


Outcome = tuple[str, float | None, str | None]
"""(status, cost, message) of one action."""

Body = Callable[[Rsi, Report, argparse.Namespace], Outcome]


def run(name: str, args: argparse.Namespace, body: Body) -> int:
    """Connect, label the scene, run ``body`` and report its outcome.

    ``body`` returns (status, cost, message). A cancel (SIGTERM) aborts the
    motion through a fresh RSI connection, so the robot stops even while a
    call of this process is blocked waiting on the driver.
    """
    report = Report()
    # The task server names the request in the environment: the scene's
    # caption then says which dispatch (the monitor's record) moves the robot.
    req = os.environ.get("RTM_REQUEST_ID")
    tag = f" [{req}]" if req else ""
    signal.signal(signal.SIGTERM, _raise_cancelled)
    signal.signal(signal.SIGINT, _raise_cancelled)
    rsi: Rsi | None = None
    try:
        rsi = Rsi(args.socket)
        rsi.set_label((getattr(args, "label", None) or name) + tag)
        status, cost, message = body(rsi, report, args)
    except Cancelled:
        if rsi is not None:
            with contextlib.suppress(RsiError):
                Rsi(rsi.socket_path).abort()
                Rsi(rsi.socket_path).set_label(f"{name}: cancelled{tag}")
        print(f"{name}: cancelled, robot stopped", file=sys.stderr, flush=True)
        return EXIT_CANCELLED
    except RsiError as err:
        return report.finish("error", None, f"{name}: {err}")
    with contextlib.suppress(RsiError, Cancelled):
        rsi.set_label(f"{name}: {status}{tag}")
    return report.finish(status, cost, message)


class MotionFailed(Exception):
    """A motion ended in error (fault, timeout, unreachable): the message says why."""


def move(
    rsi: Rsi, kind: str, target: Any, duration_s: float, timeout_s: float | None
) -> WaitResult:
    """Queue one motion and wait for it (simulated time).

    Args:
        rsi: The RSI.
        kind: "pose" (joint move to the IK of a TCP pose), "line" (Cartesian
            line) or "joints".
        target: 4 x 4 TCP pose, or joint vector for "joints".
        duration_s: Motion time.
        timeout_s: Extra simulated time allowed to finish and settle (default 3 s).

    Returns:
        The driver's wait result (``tcp_error_m``, ``q_error_rad``, ...).

    Raises:
        MotionFailed: Unreachable or out-of-limit goal, fault, timeout.
    """
    try:
        if kind == "pose":
            rsi.move_pose(target, duration_s)
        elif kind == "line":
            rsi.move_line(target, duration_s)
        else:
            rsi.move_joints(target, duration_s)
    except RsiError as err:
        if err.element.startswith("puma driver"):
            raise
        raise MotionFailed(f"limit: {err}") from None
    extra = 3.0 if timeout_s is None else timeout_s
    res = rsi.wait(timeout_s=duration_s + extra)
    if res.get("timeout"):
        rsi.abort()
        raise MotionFailed(f"timeout: motion not finished {extra:g} s after its {duration_s:g} s")
    if res["state"] == "fault":
        raise MotionFailed(f"fault: {res['fault']}")
    if res["state"] == "aborted":
        raise MotionFailed("aborted by another RSI client")
    return res


Miss = Callable[[WaitResult], str | None]
"""Why a finished motion missed its goal (from the driver's wait result), or None."""


def arrive(
    rsi: Rsi,
    report: Report,
    name: str,
    t0_s: float,
    motions: Callable[[], WaitResult],
    event: str,
    miss: Miss,
) -> Outcome:
    """The outcome of a motion action: run ``motions``, then judge the arrival.

    A :class:`MotionFailed` is an error with the event ``fault``; otherwise
    the action reports ``event`` and succeeds, or fails (the specification
    not fully met, execution may proceed) when ``miss`` says why.

    Args:
        rsi: The RSI.
        report: Where events go.
        name: The action, the first word of every message.
        t0_s: Simulated time the action began (its cost is the time since).
        motions: Queues and waits for the motions; returns the last wait result.
        event: Reported on arrival, met or not.
        miss: Why the arrival missed the goal, or None.
    """
    try:
        res = motions()
    except MotionFailed as err:
        report.event("fault")
        return "error", elapsed(rsi, t0_s), f"{name}: {err}"
    report.event(event)
    cost = elapsed(rsi, t0_s)
    why = miss(res)
    if why is not None:
        return "failure", cost, f"{name}: {why}"
    return "success", cost, None


def tcp_miss(tolerance_m: float, goal: str) -> Miss:
    """A miss when the TCP settled farther than ``tolerance_m`` from ``goal``."""

    def miss(res: WaitResult) -> str | None:
        err = res["tcp_error_m"]
        return f"TCP {err * 1000:.1f} mm from {goal}" if err > tolerance_m else None

    return miss


def joints_miss(tolerance_rad: float, goal: str) -> Miss:
    """A miss when a joint settled farther than ``tolerance_rad`` from ``goal``."""

    def miss(res: WaitResult) -> str | None:
        err = res["q_error_rad"]
        return f"joints {err:.4f} rad from {goal}" if err > tolerance_rad else None

    return miss


def descend_onto(
    rsi: Rsi,
    report: Report,
    T_goal: Any,
    height_m: float,
    durations_s: tuple[float, float],
    timeout_s: float | None,
    progress: tuple[float, str, float],
) -> WaitResult:
    """A joint move to ``height_m`` above ``T_goal``, then a Cartesian line down onto it.

    Args:
        rsi: The RSI.
        report: Where the progress goes.
        T_goal: The TCP pose to end at.
        height_m: How far above it the joint move ends.
        durations_s: Durations of the joint move and of the line down.
        timeout_s: Extra simulated time each motion may take (see :func:`move`).
        progress: (fraction, message) reported before the joint move, and the
            fraction reported with "descending" before the line.

    Returns:
        The line's wait result.
    """
    above_s, down_s = durations_s
    over_at, over_message, down_at = progress
    report.progress(over_at, over_message)
    move(rsi, "pose", lifted(T_goal, height_m), above_s, timeout_s)
    report.progress(down_at, "descending")
    return move(rsi, "line", T_goal, down_s, timeout_s)


def lifted(T: Any, dz_m: float) -> np.ndarray:
    """The pose translated by dz along world z."""
    out = np.array(T, dtype=float)
    out[2, 3] += dz_m
    return out


def elapsed(rsi: Rsi, t0_s: float) -> float:
    """Simulated seconds since t0 (the measured cost of a motion action)."""
    return float(rsi.state()["t_s"]) - t0_s

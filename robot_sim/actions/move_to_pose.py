"""move_to_pose: carry the TCP to a target pose, lifting over the table on the way.

Target ``place`` (the workcell's place pose) or ``X,Y,Z`` (world metres,
grasp orientation). Path: up by ``--via-height-m`` when below the via
height, a joint move to above the target, a Cartesian line down. Ends with
``--event`` (default ``at_place``): success within ``--tolerance-m``,
failure beyond; error with ``fault`` on a joint fault, unreachable pose or
timeout.
"""

from __future__ import annotations

import sys

import numpy as np

from robot_sim.actions import _common
from robot_sim.protocol import grasp_pose


def _target(st, text: str) -> np.ndarray:
    if text == "place":
        return np.array(st["place_T_world_tcp"])
    try:
        x, y, z = (float(v) for v in text.split(","))
    except ValueError:
        raise _common.MotionFailed(f"--target must be 'place' or X,Y,Z, got {text!r}") from None
    return grasp_pose(x, y, z)


def _body(rsi, report, args):
    st = rsi.state()
    t0 = st["t_s"]

    def motions():
        T_goal = _target(st, args.target)
        via = T_goal[2, 3] + args.via_height_m
        T_now = np.array(st["T_world_tcp"])
        if args.via_height_m > 0 and T_now[2, 3] < via - 0.01:
            report.progress(0.0, "lifting")
            _common.move(
                rsi, "line", _common.lifted(T_now, via - T_now[2, 3]), args.lift_s, args.timeout_s
            )
        durations = (args.duration_s, args.descend_s)
        progress = (0.3, "moving over the target", 0.8)
        return _common.descend_onto(
            rsi, report, T_goal, args.via_height_m, durations, args.timeout_s, progress
        )

    miss = _common.tcp_miss(args.tolerance_m, "the target")
    return _common.arrive(rsi, report, "move_to_pose", t0, motions, args.event, miss)


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    ap = _common.parser("move_to_pose", __doc__.splitlines()[0])
    ap.add_argument("--target", default="place", help="'place' or X,Y,Z in metres")
    ap.add_argument("--via-height-m", type=float, default=0.08)
    ap.add_argument("--lift-s", type=float, default=0.5)
    ap.add_argument("--duration-s", type=float, default=1.2)
    ap.add_argument("--descend-s", type=float, default=0.5)
    ap.add_argument("--tolerance-m", type=float, default=0.01)
    ap.add_argument("--event", default="at_place", help="event reported on arrival")
    return _common.run("move_to_pose", ap.parse_args(argv), _body)


if __name__ == "__main__":
    sys.exit(main())

"""approach: move the gripper above the located object and descend onto it.

A joint move to ``--height-m`` above the estimate from ``locate_object``,
then a Cartesian line down to the grasp pose. Ends with ``at_object``:
success when the TCP settles within ``--tolerance-m`` of the grasp pose,
failure (still ``at_object``) when farther. Error with ``fault``: nothing
located, goal out of reach, a joint fault (stall, limit) or a timeout.
"""

from __future__ import annotations

import sys

import numpy as np

from robot_sim.actions import _common


def _body(rsi, report, args):
    st = rsi.state()
    t0 = st["t_s"]
    if st["located"] is None:
        report.event("fault")
        return "error", 0.0, "approach: no located object (run locate_object first)"
    T_grasp = np.array(st["located"]["T_world_tcp"])

    def motions():
        durations = (args.duration_s, args.descend_s)
        progress = (0.0, "moving above the object", 0.6)
        return _common.descend_onto(
            rsi, report, T_grasp, args.height_m, durations, args.timeout_s, progress
        )

    miss = _common.tcp_miss(args.tolerance_m, "the grasp pose")
    return _common.arrive(rsi, report, "approach", t0, motions, "at_object", miss)


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    ap = _common.parser("approach", __doc__.splitlines()[0])
    ap.add_argument("--height-m", type=float, default=0.08, help="approach height above the object")
    ap.add_argument("--duration-s", type=float, default=1.2)
    ap.add_argument("--descend-s", type=float, default=0.6)
    ap.add_argument("--tolerance-m", type=float, default=0.01)
    return _common.run("approach", ap.parse_args(argv), _body)


if __name__ == "__main__":
    sys.exit(main())

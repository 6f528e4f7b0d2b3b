"""release: open the gripper and retreat upwards.

Success with ``released`` when an object was let go and the retreat line
finished; failure when nothing was held (no event) or the retreat could not
be made (``released`` still reported: the object is down).
"""

from __future__ import annotations

import sys

import numpy as np

from robot_sim.actions import _common


def _body(rsi, report, args):
    st = rsi.state()
    t0 = st["t_s"]
    res = rsi.gripper(close=False)
    if res["object"] is None:
        return "failure", _common.elapsed(rsi, t0), "release: nothing was held"
    report.event("released")
    if args.retreat_m > 0:
        T = _common.lifted(np.array(rsi.state()["T_world_tcp"]), args.retreat_m)
        try:
            _common.move(rsi, "line", T, args.duration_s, args.timeout_s)
        except _common.MotionFailed as err:
            return "failure", _common.elapsed(rsi, t0), f"release: retreat not made ({err})"
    return "success", _common.elapsed(rsi, t0), None


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    ap = _common.parser("release", __doc__.splitlines()[0])
    ap.add_argument("--retreat-m", type=float, default=0.08)
    ap.add_argument("--duration-s", type=float, default=0.5)
    return _common.run("release", ap.parse_args(argv), _body)


if __name__ == "__main__":
    sys.exit(main())

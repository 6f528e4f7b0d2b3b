"""grasp: close the gripper on the object at the TCP.

Success with ``grasped`` when an object lies within the gripper's tolerance
and closer than ``--centre-tolerance-m`` to the TCP; failure (still
``grasped``) when it was caught off-centre; error with ``grasp_missed``
when the jaws closed on nothing.
"""

from __future__ import annotations

import sys

from robot_sim.actions import _common


def _body(rsi, report, args):
    t0 = rsi.state()["t_s"]
    res = rsi.gripper(close=True)
    cost = _common.elapsed(rsi, t0)
    if res["held"] is None:
        report.event("grasp_missed")
        return "error", cost, "grasp: nothing between the jaws"
    report.event("grasped")
    off = res.get("offset_m") or 0.0
    if off > args.centre_tolerance_m:
        return "failure", cost, f"grasp: object caught {off * 1000:.1f} mm off-centre"
    return "success", cost, None


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    ap = _common.parser("grasp", __doc__.splitlines()[0])
    ap.add_argument("--centre-tolerance-m", type=float, default=0.006)
    return _common.run("grasp", ap.parse_args(argv), _body)


if __name__ == "__main__":
    sys.exit(main())

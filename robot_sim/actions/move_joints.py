"""move_joints: joint-space quintic to a configuration given in radians.

``--q q1,...,q6`` or ``--q home``. Ends with ``--event`` (default
``at_joints``): success within ``--tolerance-rad``, failure beyond; error
with ``fault`` on a goal outside the joint limits, a joint fault or a
timeout.
"""

from __future__ import annotations

import sys

from robot_sim.actions import _common


def _body(rsi, report, args):
    st = rsi.state()
    t0 = st["t_s"]

    def motions():
        if args.q == "home":
            q = st["home_q_rad"]
        else:
            try:
                q = [float(v) for v in args.q.split(",")]
            except ValueError:
                raise _common.MotionFailed(
                    f"--q must be 6 comma-separated angles, got {args.q!r}"
                ) from None
        return _common.move(rsi, "joints", q, args.duration_s, args.timeout_s)

    miss = _common.joints_miss(args.tolerance_rad, "the goal")
    return _common.arrive(rsi, report, "move_joints", t0, motions, args.event, miss)


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    ap = _common.parser("move_joints", __doc__.splitlines()[0])
    ap.add_argument("--q", required=True, help="6 angles in rad, comma-separated, or 'home'")
    ap.add_argument("--duration-s", type=float, default=1.5)
    ap.add_argument("--tolerance-rad", type=float, default=0.02)
    ap.add_argument("--event", default="at_joints")
    return _common.run("move_joints", ap.parse_args(argv), _body)


if __name__ == "__main__":
    sys.exit(main())

"""home: return to the home pose; ``--recover`` first stops, opens and lifts.

Ends with ``at_home``: success when the joints settle within
``--tolerance-rad`` of home, failure (still ``at_home``) beyond; error with
``fault`` on a joint fault or timeout. With ``--recover`` (the net's
recover_home) the program first aborts any motion, opens the gripper
(dropping what it holds) and tries a short lift before going home.
"""

from __future__ import annotations

import contextlib
import sys

import numpy as np

from robot_sim.actions import _common


def _body(rsi, report, args):
    st = rsi.state()
    t0 = st["t_s"]

    def motions():
        if args.recover:
            report.progress(0.0, "recovering: stop, open, lift")
            rsi.abort()
            rsi.gripper(close=False)
            T = np.array(rsi.state()["T_world_tcp"])
            # Best effort: going home is what matters.
            with contextlib.suppress(_common.MotionFailed):
                _common.move(rsi, "line", _common.lifted(T, args.lift_m), 0.5, args.timeout_s)
        report.progress(0.3, "going home")
        return _common.move(rsi, "joints", st["home_q_rad"], args.duration_s, args.timeout_s)

    miss = _common.joints_miss(args.tolerance_rad, "home")
    return _common.arrive(rsi, report, "home", t0, motions, "at_home", miss)


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    ap = _common.parser("home", __doc__.splitlines()[0])
    ap.add_argument("--recover", action="store_true")
    ap.add_argument("--lift-m", type=float, default=0.06)
    ap.add_argument("--duration-s", type=float, default=1.5)
    ap.add_argument("--tolerance-rad", type=float, default=0.02)
    ap.add_argument("--label", default=None)
    args = ap.parse_args(argv)
    if args.label is None:
        args.label = "recover_home" if args.recover else "home"
    return _common.run("home", args, _body)


if __name__ == "__main__":
    sys.exit(main())

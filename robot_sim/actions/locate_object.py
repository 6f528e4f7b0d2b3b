"""locate_object: find the object by averaging N camera pictures (paper III.A).

The three alternatives of the pick-and-place net (locate_avg1/4/16) are this
program with ``--pictures`` 1, 4 or 16: reliability grows with the number
of pictures (Rayleigh closed form, :mod:`robot_sim.vision`) and so does the
cost, which is reported as the number of pictures.

Success (estimate within tolerance): event ``object_located``, exit 0; the
driver keeps the estimate for ``approach``. Otherwise (out of tolerance, or
the camera is blind): event ``object_not_found``, status error, exit 2.
"""

from __future__ import annotations

import sys

from robot_sim.actions import _common


def _body(rsi, report, args):
    report.progress(0.0, f"taking {args.pictures} picture(s)")
    res = rsi.locate(args.pictures)
    if res["success"]:
        report.event("object_located")
        return "success", res["cost"], None
    report.event("object_not_found")
    return "error", res["cost"], f"locate_object: object not found ({res['reason']})"


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    ap = _common.parser("locate_object", __doc__.splitlines()[0])
    ap.add_argument("--pictures", type=int, default=1, help="pictures averaged (1..256)")
    ap.add_argument("--label", default=None)
    args = ap.parse_args(argv)
    if not 1 <= args.pictures <= 256:
        ap.error("--pictures must be 1..256")
    args.label = args.label or f"locate_avg{args.pictures}"
    return _common.run("locate_object", args, _body)


if __name__ == "__main__":
    sys.exit(main())

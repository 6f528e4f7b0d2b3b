"""``rtm reliability FILE --deadline T ... [--success PLACE=N ...] [--json]``.

Task reliability and completion time of the GSPN of a net (paper II.C):
``p_success`` (the task reaches its success marking: the interpretation's
goal marking, or the ``--success`` places), ``p_failure`` (it ends in another
dead marking), ``mean_time`` (expected time to either; "inf" when the task
may run forever) and ``cdf``, P(T <= t) for every deadline t, with
``cdf_success`` = P(success by t). Primitive-task reliabilities come from the
selected actions (J = 1 - R + rho C) or ``--reliability PLACE=R``.

Exit codes: 0 done, 2 bad input or timeless trap, 3 state limit reached.
"""

from __future__ import annotations

import argparse
import sys

from backend.analysis.catalogue import ReliabilityParams, ReliabilityResult
from backend.analysis.gspn import analyze_reliability
from backend.commands._common import UsageError, load_document, print_json
from backend.commands._options import add_state_space_command, params_from_args
from backend.commands.gspn import solve

SUMMARY = "task reliability, mean completion time, P(T <= deadline)"
DESCRIPTION = "Reliability and completion time of a task GSPN (paper II.C; docs/gspn.md)."


def _pairs(values: list[str], what: str, kind: type) -> dict[str, float]:
    out: dict[str, float] = {}
    for item in values:
        place, sep, num = item.rpartition("=")
        if not sep or not place:
            raise UsageError(f"--{what} {item!r}: expected PLACE=VALUE")
        try:
            out[place] = kind(num)
        except ValueError:
            raise UsageError(f"--{what} {item!r}: {num!r} is not a number") from None
    return out


def register(sub: argparse._SubParsersAction) -> None:
    p = add_state_space_command(sub, "reliability", SUMMARY, DESCRIPTION, ReliabilityParams)
    p.add_argument(
        "--deadline",
        action="extend",
        nargs="+",
        type=float,
        default=[],
        metavar="T",
        help="deadline(s) in seconds for P(T <= t); repeatable",
    )
    p.add_argument(
        "--success",
        action="append",
        default=[],
        metavar="PLACE=N",
        help="success marking (default: interpretation.goal_marking); repeatable",
    )
    p.add_argument(
        "--reliability",
        action="append",
        default=[],
        metavar="PLACE=R",
        help="reliability of a P-timed primitive-task place; repeatable",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    success = {p: int(v) for p, v in _pairs(args.success, "success", int).items()}
    rel = _pairs(args.reliability, "reliability", float)
    params = params_from_args(
        ReliabilityParams,
        args,
        deadlines=list(args.deadline),
        success=success or None,
        reliability=rel or None,
    )
    doc = load_document(args.file)
    res = solve(
        "reliability",
        args.json,
        lambda: analyze_reliability(
            doc,
            params.deadlines,
            success=params.success,
            reliability=params.reliability,
            max_states=params.max_states,
        ),
    )
    if isinstance(res, int):
        return res
    figures = ReliabilityResult.of(res, finite=False).model_dump()
    if args.json:
        print_json(figures)
        return 0
    out = sys.stdout
    out.write(f"{args.file}: task reliability\n")
    out.write(f"  P(success) = {res.p_success:.6g}, P(failure) = {res.p_failure:.6g}\n")
    out.write(f"  mean time to completion = {res.mean_time:.6g} s\n")
    for (t, p), (_, ps) in zip(res.cdf, res.cdf_success, strict=True):
        out.write(f"  P(T <= {t:g}) = {p:.6g}   P(success by {t:g}) = {ps:.6g}\n")
    return 0

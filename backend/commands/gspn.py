"""``rtm gspn FILE [--json] [--max-states N] [--tol T]``: GSPN steady state.

Prints the numbers of tangible and vanishing markings, the mean number of
tokens per place and the throughput (firings per second) of every transition
at steady state, with the residual ||pi Q||_1 of the solution (docs/gspn.md).

Exit codes: 0 done, 2 bad input, timeless trap or no unique steady state
(message on stderr naming the markings), 3 state limit reached, 1 the solver
did not reach the tolerance.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from typing import TypeVar

from backend.analysis.catalogue import GspnParams, GspnResult
from backend.analysis.ctmc import CtmcError
from backend.analysis.gspn import analyze_steady_state
from backend.analysis.gspn_space import StateLimitReached
from backend.commands._common import EXIT_LIMIT, UsageError, eprint, load_document, print_json
from backend.commands._options import add_options, add_state_space_command, params_from_args
from backend.petri.errors import NetError

T = TypeVar("T")


def solve(command: str, json_out: bool, compute: Callable[[], T]) -> T | int:
    """Run a GSPN solution with the exit-code contract of the GSPN commands.

    Returns the result, or the exit code when there is none: a bad net
    (GspnError included) is a UsageError (2); the state limit prints
    ``{"partial": true, "max_states": N}`` under --json and gives 3; a solver
    that misses its tolerance gives 1.
    """
    try:
        return compute()
    except NetError as err:
        raise UsageError(str(err)) from None
    except StateLimitReached as err:
        eprint(f"rtm {command}: {err}")
        if json_out:
            print_json({"partial": True, "max_states": err.limit})
        return EXIT_LIMIT
    except CtmcError as err:
        eprint(f"rtm {command}: {err}")
        return 1


SUMMARY = "GSPN steady state: mean tokens per place, throughput per transition"
DESCRIPTION = "Steady state of the GSPN of a net (paper II.C; docs/gspn.md)."


def register(sub: argparse._SubParsersAction) -> None:
    p = add_state_space_command(sub, "gspn", SUMMARY, DESCRIPTION, GspnParams)
    add_options(p, GspnParams, ["tol"])
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    params = params_from_args(GspnParams, args)
    doc = load_document(args.file)
    res = solve(
        "gspn",
        args.json,
        lambda: analyze_steady_state(doc, max_states=params.max_states, tol=params.tol),
    )
    if isinstance(res, int):
        return res
    figures = GspnResult.of(res).model_dump()
    if args.json:
        print_json(figures)
        return 0
    out = sys.stdout
    out.write(f"{args.file}: GSPN steady state\n")
    out.write(
        f"  {res.tangible_markings} tangible, {res.vanishing_markings} vanishing markings; "
        f"solver {res.method}, {res.iterations} iterations, residual {res.residual:.2e}\n"
    )
    out.write("  mean tokens:\n")
    for p, v in res.mean_tokens.items():
        out.write(f"    {p:<24} {v:.6g}\n")
    out.write("  throughput (1/s):\n")
    for t, v in res.throughput.items():
        out.write(f"    {t:<24} {v:.6g}\n")
    return 0

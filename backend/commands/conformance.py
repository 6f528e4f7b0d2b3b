"""``rtm conformance NET LOG.xes``: token-based replay of an event log on a net.

Every trace's firing sequence is replayed from the initial marking (van der
Aalst, Process Mining, 2nd ed., sec. 8.2); fitness = 1/2(1 - m/c) +
1/2(1 - r/p) per trace and over the log, with the transitions that fired
without being enabled and the places where tokens were missing or left.
Logs of rtm (``rtm run --xes``, the service's export) and of other tools
(pm4py, ProM) are read alike. Exit codes: 0 done (whatever the fitness),
2 bad input (net, log, final marking).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from backend.commands._common import UsageError, add_net_command, load_document, print_json
from backend.export import read_xes
from backend.petri.errors import NetError
from backend.petri.limits import loads_json
from backend.services.conformance import ConformancePublic, check_xes, require_traces


def register(sub: argparse._SubParsersAction) -> None:
    p = add_net_command(
        sub,
        "conformance",
        "token-based replay of an XES log on the net: fitness, failing places",
        __doc__,
        metavar="NET",
    )
    p.add_argument("log", metavar="LOG.xes", help="XES event log")
    p.add_argument(
        "--final-marking",
        metavar="JSON",
        help="marking consumed at the end of each trace, e.g. '{\"done\": 1}' (default: the "
        "one reachable marking satisfying the goal marking, else the one dead marking)",
    )
    p.set_defaults(func=run)


def _final(text: str | None) -> dict[str, int] | None:
    if text is None:
        return None
    try:
        data = loads_json(text, "--final-marking")
    except NetError as err:
        raise UsageError(str(err)) from None
    if not isinstance(data, dict) or not all(
        isinstance(k, str) and isinstance(v, int) and not isinstance(v, bool)
        for k, v in data.items()
    ):
        raise UsageError(
            '--final-marking: expected a JSON object of place -> count, e.g. {"done": 1}'
        )
    return data


def _print(result: ConformancePublic) -> None:
    print(
        f"fitness {result.fitness:.6f} over {result.traces} trace(s), "
        f"{result.fitting_traces} fitting; p={result.produced} c={result.consumed} "
        f"m={result.missing} r={result.remaining}"
    )
    final = ", ".join(f"{p}={n}" for p, n in result.final_marking.items()) or "empty"
    print(f"  final marking: {final}")
    if result.failing_transitions:
        print(
            "  fired while not enabled: "
            + ", ".join(f"{t} ({n})" for t, n in sorted(result.failing_transitions.items()))
        )
    for place in result.failing_places:
        m, r = result.missing_by_place.get(place, 0), result.remaining_by_place.get(place, 0)
        print(f"  place {place}: {m} missing, {r} remaining")
    for t in result.per_trace:
        if t.fitness < 1.0 or t.unknown_activities:
            extra = ""
            if t.unknown_activities:
                extra = " unknown: " + ", ".join(sorted(t.unknown_activities))
            print(f"  trace {t.name}: fitness {t.fitness:.6f}{extra}")


def run(args: argparse.Namespace) -> int:
    doc = load_document(args.file)
    final = _final(args.final_marking)
    if not Path(args.log).is_file():
        raise UsageError(f"{args.log}: no such file")
    try:
        result = require_traces(check_xes(doc, read_xes(args.log), final))
    except NetError as err:
        raise UsageError(
            f"{args.log}: {err}" if err.element.startswith(("XES", "log")) else str(err)
        ) from None
    except OSError as err:
        raise UsageError(f"{args.log}: cannot read ({err.strerror})") from None
    if args.json:
        print_json(result.model_dump())
    else:
        _print(result)
    return 0

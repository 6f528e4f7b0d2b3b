"""``rtm evaluate FILE``: the task language with R, C and J per string (paper III.A-B).

The net's concurrent branches are reduced to macro-places, the strings are
read from the coverability tree of the reduced net, and each string gets
its reliability and cost by eqs. (6)-(7) and J = 1 - R + rho C (eq. (5));
the strings are ranked by J and the best is named. The method needs a
bounded net: on an unbounded one (omega in the coverability tree) the
command stops with exit 2 naming the unbounded places, unless
``--allow-unbounded`` asks for the language cut by the cycle bound, which is
then marked as truncated (``unbounded_places``, ``truncated_language`` in
the JSON). Exit codes: 0 done, 2 bad input, 3 the string limit was reached
(partial list).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from backend.analysis.catalogue import EvaluateParams
from backend.analysis.cost import Evaluation, evaluate_document
from backend.analysis.coverability import coverability_tree
from backend.analysis.language import text
from backend.commands._common import (
    EXIT_LIMIT,
    UsageError,
    add_net_command,
    load_document,
    print_json,
)
from backend.commands._options import add_options, params_from_args
from backend.learning.automaton import LearningError, LearningState
from backend.petri.compiled import CompiledNet
from backend.petri.document import NetDocument
from backend.petri.errors import NetError
from backend.petri.limits import loads_json

UNBOUNDED_CHECK_NODES = 50_000
"""Coverability-tree nodes built to find omega places before evaluating."""


def register(sub: argparse._SubParsersAction) -> None:
    p = add_net_command(
        sub, "evaluate", "task strings with reliability, cost and J (paper eqs. 1-7)", __doc__
    )
    add_options(p, EvaluateParams, ["rho", "cycle_bound", "policy"])
    p.add_argument(
        "--state", help="learning state file (rtm learn --save-state) for --policy learned"
    )
    add_options(p, EvaluateParams, ["max_strings"])
    p.add_argument(
        "--allow-unbounded",
        action="store_true",
        help="on an unbounded net, list the language cut by the cycle bound (marked truncated)",
    )
    p.add_argument(
        "--tree",
        action="store_true",
        help="add each string's structure (seq/par/macro) to the JSON",
    )
    p.set_defaults(func=run)


def load_state(path: str) -> LearningState:
    if not Path(path).exists():
        raise UsageError(f"{path}: no such file")
    try:
        data = loads_json(Path(path).read_text(encoding="utf-8"), path)
    except (OSError, UnicodeDecodeError) as err:
        raise UsageError(f"{path}: cannot read the learning state ({err})") from None
    except NetError as err:  # invalid JSON, or beyond the input bounds
        raise UsageError(str(err)) from None
    try:
        return LearningState.from_dict(data)
    except LearningError as err:
        raise UsageError(f"{path}: {err}") from None


def evaluation_to_dict(ev: Evaluation, name: str, tree: bool = False) -> dict[str, object]:
    best = ev.best
    return {
        "net": name,
        "rho": ev.rho,
        "policy": ev.policy,
        "cycle_bound": ev.language.cycle_bound,
        "limit_reached": ev.language.limit_reached,
        "strings": [s.to_dict(tree) for s in ev.strings],
        "best": best.to_dict(tree) if best else None,
        "tasks": {
            place: {
                "R": f.reliability,
                "C": f.cost,
                "J": f.cost_function(ev.rho),
                "action": action,
            }
            for place, (f, action) in ev.tasks.items()
        },
        "actions": {
            place: [
                {
                    "name": a.action,
                    "R": a.reliability,
                    "C": a.cost,
                    "J": a.figures.cost_function(ev.rho),
                    "element": a.element,
                }
                for a in figs
            ]
            for place, figs in ev.actions.items()
        },
        "macros": {
            m.place: {"condition": m.condition, "string": text(m.body)}
            for m in ev.reduced.macros.values()
        },
        "dropped": [
            {"fork": d.fork, "choices": list(d.choices), "reason": d.reason}
            for d in ev.reduced.dropped
        ],
    }


def unbounded_places(doc: NetDocument) -> list[str]:
    """Places holding omega in the net's coverability tree (Karp-Miller; Murata
    1989, sec. IV-A): the places that can hold arbitrarily many tokens."""
    tree = coverability_tree(CompiledNet.from_net(doc.net), max_nodes=UNBOUNDED_CHECK_NODES)
    return list(tree.omega_places)


def run(args: argparse.Namespace) -> int:
    params = params_from_args(EvaluateParams, args)
    doc = load_document(args.file)
    try:
        unbounded = unbounded_places(doc)
    except NetError as err:
        raise UsageError(str(err)) from None
    if unbounded and not args.allow_unbounded:
        raise UsageError(
            f"the net is unbounded: place(s) {', '.join(unbounded)} can hold arbitrarily many "
            "tokens (omega in the coverability tree), and the task language of the paper's "
            "method needs a bounded net; --allow-unbounded lists the language cut by the "
            "cycle bound, marked as truncated"
        )
    probabilities = None
    if args.policy == "learned":
        if not args.state:
            raise UsageError("--policy learned needs --state FILE")
        probabilities = load_state(args.state).probabilities()
    elif args.state:
        raise UsageError("--state is only used with --policy learned")
    try:
        ev = evaluate_document(
            doc,
            rho=params.rho,
            cycle_bound=params.cycle_bound,
            policy=params.policy,
            probabilities=probabilities,
            max_strings=params.max_strings,
        )
    except NetError as err:
        raise UsageError(str(err)) from None
    out = evaluation_to_dict(ev, doc.name or Path(args.file).name, args.tree)
    out["unbounded_places"] = unbounded
    out["truncated_language"] = bool(unbounded)
    if args.json:
        print_json(out)
    else:
        if unbounded:
            print(
                f"unbounded net (place(s) {', '.join(unbounded)}): the language below is "
                f"truncated by the cycle bound {args.cycle_bound}, not the net's whole language"
            )
        print(f"rho = {ev.rho:.6g}, policy {ev.policy}, {len(ev.strings)} string(s)")
        for m in ev.reduced.macros.values():
            print(f"  macro {m.place} [{m.condition or 'true'}] = {text(m.body)}")
        for s in ev.strings:
            mark = "  (truncated)" if s.string.truncated else ""
            print(
                f"  J={s.cost_function:.6f}  R={s.figures.reliability:.6f}  "
                f"C={s.figures.cost:.6f}  {s.string.text}{mark}"
            )
        if ev.best:
            print(f"best: {ev.best.string.text}")
        if ev.language.limit_reached:
            print(f"string limit {args.max_strings} reached: the list is partial")
    return EXIT_LIMIT if ev.language.limit_reached else 0

"""``rtm learn FILE --episodes N --seed S``: simulate the learning scheme (paper III.C).

Each primitive task is played N times against its alternative actions, whose
reliability and cost are known (eqs. (1)-(4)); the learner updates its
estimates by eq. (8) and its probabilities by eqs. (9)-(10). The same seed
gives the same curves. ``--save-state`` writes the learning state that
``rtm evaluate --policy learned --state`` reads; ``--q-episodes`` also runs
Q-learning at the free-choice decision points of the net.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path

import numpy as np

from backend.analysis.catalogue import LearnParams
from backend.analysis.cost import all_action_figures, default_rho, task_figures
from backend.commands._common import (
    UsageError,
    add_net_command,
    fraction,
    load_document,
    non_negative_int,
    print_json,
)
from backend.commands._options import add_options, params_from_args
from backend.commands.evaluate import load_state
from backend.learning.automaton import ActionLearner, LearningError, LearningState
from backend.learning.qlearning import QLearner, TaskOutcome, decision_points, train
from backend.learning.simulation import simulate_task
from backend.petri.compiled import CompiledNet
from backend.petri.conditions import TRUE
from backend.petri.document import NetDocument
from backend.petri.errors import NetError


def register(sub: argparse._SubParsersAction) -> None:
    p = add_net_command(
        sub, "learn", "simulate the learning of the optimal actions (paper eqs. 8-10)", __doc__
    )
    add_options(p, LearnParams, ["episodes", "seed"], required=["episodes", "seed"])
    add_options(p, LearnParams, ["rho", "exploration"])
    p.add_argument(
        "--error-share",
        type=fraction,
        default=0.0,
        help="share of unsuccessful runs reported as error",
    )
    p.add_argument(
        "--every", type=non_negative_int, default=1, help="keep every k-th curve point (default 1)"
    )
    p.add_argument("--state", help="continue from this learning state")
    p.add_argument("--save-state", help="write the final learning state here")
    p.add_argument(
        "--q-episodes",
        type=non_negative_int,
        default=0,
        help="also run Q-learning at decision points",
    )
    p.set_defaults(func=run)


def _learners(
    doc: NetDocument, rho: float, exploration: float, state: LearningState | None
) -> tuple[dict[str, ActionLearner], dict[str, list[float]], dict[str, list[dict[str, object]]]]:
    figures = all_action_figures(doc)
    # A task the net does not have means a state of another net (or of
    # renamed places): resuming would silently start afresh and lose it.
    foreign = sorted(set(state.learners) - set(figures)) if state is not None else []
    if foreign:
        raise UsageError(
            f"learning state: {', '.join(foreign)}: not a primitive task of this net "
            "(a state of another net?)"
        )
    learners: dict[str, ActionLearner] = {}
    truth: dict[str, list[float]] = {}
    table: dict[str, list[dict[str, object]]] = {}
    for place, figs in figures.items():
        names = [f.action for f in figs]
        truth[place] = [f.reliability for f in figs]
        table[place] = [
            {
                "name": f.action,
                "reliability": f.reliability,
                "cost": f.cost,
                "J": f.figures.cost_function(rho),
            }
            for f in figs
        ]
        if state is not None and place in state.learners:
            learner = state.learners[place]
            if list(learner.actions) != names:
                raise UsageError(
                    f"learning state of {place}: actions {', '.join(learner.actions)} do not "
                    f"match the net's {', '.join(names)}"
                )
            # The learner goes on with the rho and costs of eq. (9) it was saved
            # with; the output's J and rho must be the same figures.
            costs = [f.cost for f in figs]
            same = zip(learner.costs, costs, strict=True)  # same actions: same length
            if not all(math.isclose(a, b, rel_tol=1e-12) for a, b in same):
                raise UsageError(
                    f"learning state of {place}: action costs "
                    f"{', '.join(f'{c:g}' for c in learner.costs)} do not match the net's "
                    f"{', '.join(f'{c:g}' for c in costs)} (the net changed since it was saved?)"
                )
            if not math.isclose(learner.rho, rho, rel_tol=1e-12):
                raise UsageError(
                    f"learning state of {place}: learned with rho {learner.rho:g}, but this "
                    f"run has rho {rho:g} (give --rho {learner.rho:g}, or start afresh)"
                )
        else:
            try:
                learner = ActionLearner(
                    place, names, [f.cost for f in figs], rho, exploration=exploration
                )
            except LearningError as err:
                raise UsageError(str(err)) from None
        learners[place] = learner
    return learners, truth, table


def _save(state: LearningState, path: str) -> None:
    target = Path(path)
    tmp = target.with_name(target.name + ".tmp")
    try:
        tmp.write_text(json.dumps(state.to_dict(), indent=1) + "\n", encoding="utf-8")
        os.replace(tmp, target)
    except OSError as err:
        raise UsageError(f"{path}: cannot write the learning state ({err.strerror})") from None


def _q_learning(
    doc: NetDocument, rho: float, episodes: int, rng: np.random.Generator
) -> dict[str, object]:
    net = CompiledNet.from_net(doc.net)
    interp = doc.interpretation
    conditions = doc.conditions()
    driven = {t for t, c in conditions.items() if c != TRUE}
    outcomes = {}
    for task, figs in all_action_figures(doc).items():
        spec = interp.task_for_place(task)
        assert spec is not None
        best, _ = task_figures(figs, rho, "best")
        driven.update(spec.success_transitions, spec.failure_transitions, spec.error_transitions)
        outcomes[task] = TaskOutcome(
            best.reliability,
            spec.success_transitions,
            spec.failure_transitions,
            spec.error_transitions,
        )
    points = decision_points(net, driven)
    learner = QLearner(net.place_ids)
    results = train(net, learner, points, outcomes, episodes, rng, goal=interp.goal_marking)
    return {
        "decision_points": [{"place": d.place, "transitions": list(d.transitions)} for d in points],
        "episodes": episodes,
        "success_rate": (sum(r.success for r in results) / episodes) if episodes else None,
        "q_values": learner.values(),
    }


def run(args: argparse.Namespace) -> int:
    params = params_from_args(LearnParams, args)
    doc = load_document(args.file)
    state = load_state(args.state) if args.state else None
    if args.every < 1:
        raise UsageError("--every must be at least 1")
    try:
        figures = all_action_figures(doc)
        rho = (
            default_rho(f for fs in figures.values() for f in fs)
            if params.rho is None
            else params.rho
        )
        learners, truth, table = _learners(doc, rho, params.exploration, state)
        seeds = np.random.SeedSequence(args.seed).spawn(len(learners) + 1)
        tasks: dict[str, object] = {}
        for (place, learner), seed in zip(learners.items(), seeds, strict=False):
            curve = simulate_task(
                learner, truth[place], args.episodes, np.random.default_rng(seed), args.error_share
            )
            optimal = min(table[place], key=lambda a: a["J"])["name"]  # type: ignore[arg-type, return-value]
            tasks[place] = {
                "actions": table[place],
                "optimal": optimal,
                "curves": [
                    c.to_dict()
                    for c in curve
                    if c.episode % args.every == 0 or c.episode == len(curve)
                ],
                "final_choice": learner.best_action(),
                "final": {
                    "estimates": dict(zip(learner.actions, learner.estimates, strict=True)),
                    "probabilities": dict(zip(learner.actions, learner.probabilities, strict=True)),
                    "trials": dict(zip(learner.actions, learner.trials, strict=True)),
                    "errors": dict(zip(learner.actions, learner.errors, strict=True)),
                },
            }
        q = (
            _q_learning(doc, rho, args.q_episodes, np.random.default_rng(seeds[-1]))
            if args.q_episodes
            else None
        )
    except (NetError, LearningError) as err:
        raise UsageError(str(err)) from None
    final_state = LearningState(learners)
    if args.save_state:
        _save(final_state, args.save_state)
    out: dict[str, object] = {
        "net": doc.name or Path(args.file).name,
        "episodes": args.episodes,
        "seed": args.seed,
        "rho": rho,
        "exploration": args.exploration,
        "tasks": tasks,
    }
    if q is not None:
        out["q_learning"] = q
    if args.save_state:
        out["state_saved"] = args.save_state
    if args.json:
        print_json(out)
    else:
        print(f"{args.episodes} episode(s) per primitive task, seed {args.seed}, rho = {rho:.6g}")
        for place, entry in tasks.items():
            assert isinstance(entry, dict)
            final = entry["final"]
            print(f"  {place}: final choice {entry['final_choice']} (optimal {entry['optimal']})")
            for name, p in final["probabilities"].items():
                est = final["estimates"][name]
                print(f"    {name}: p={p:.4f}  R_hat={est:.4f}  n={final['trials'][name]}")
        if q is not None:
            print(f"  Q-learning: success rate {q['success_rate']}")
            for s, vals in q["q_values"].items():  # type: ignore[union-attr]
                print(f"    {s}: " + ", ".join(f"{t}={v:.4f}" for t, v in vals.items()))
    return 0

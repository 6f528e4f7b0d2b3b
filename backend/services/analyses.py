"""The analyses the service offers, as functions of a net document and the
kind's parameters (:mod:`backend.analysis.catalogue`).

Each returns its kind's result model. They run inside job processes
(:mod:`backend.services.jobs`), never in the web server's process, so a long
analysis cannot hold the server's interpreter; :func:`run_analysis` is the
job's entry point and hands back the result as JSON data.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from pydantic import JsonValue

from backend.analysis.catalogue import (
    CoverabilityParams,
    CoverabilityResult,
    EvaluateParams,
    EvaluateResult,
    GspnParams,
    GspnResult,
    LearnParams,
    LearnResult,
    Params,
    QualitativeParams,
    QualitativeResult,
    ReliabilityParams,
    ReliabilityResult,
    Result,
    parse_params,
)
from backend.petri.compiled import CompiledNet
from backend.petri.document import NetDocument, document_from_dict
from backend.petri.errors import NetError
from backend.petri.marking import OMEGA

Progress = Callable[[str, int], None]


def _lower_priority() -> None:
    """Job processes yield the CPU to the web server (nice 10, once)."""
    import multiprocessing
    import os

    if multiprocessing.parent_process() is not None and os.nice(0) < 10:
        os.nice(10 - os.nice(0))


def qualitative(doc: NetDocument, params: QualitativeParams, progress: Progress) -> Result:
    from backend.analysis.report import qualitative_report

    report = qualitative_report(doc, max_states=params.max_states, progress=progress)
    return QualitativeResult.model_validate(report.figures)


def coverability(doc: NetDocument, params: CoverabilityParams, progress: Progress) -> Result:
    """The coverability tree as a graph the editor can draw."""
    from backend.analysis.coverability import coverability_tree

    progress("coverability", 0)
    tree = coverability_tree(CompiledNet.from_net(doc.net), max_nodes=params.max_nodes)
    nodes = [
        {
            "id": n.id,
            "marking": {p: ("omega" if v is OMEGA else v) for p, v in n.marking.items()},
            "kind": n.kind.value,
            "parent": n.parent,
            "via": n.via,
            "depth": n.depth,
            "duplicate_of": n.duplicate_of,
        }
        for n in tree.nodes
    ]
    edges = [
        {"source": i, "transition": t, "target": child}
        for i, kids in enumerate(tree.children)
        for t, child in kids
    ]
    return CoverabilityResult.model_validate(
        {
            "nodes": nodes,
            "edges": edges,
            "omega_places": list(tree.omega_places),
            "bounded": tree.bounded,
            "complete": tree.complete,
            "approximate": tree.approximate,
            "notes": list(tree.notes),
        }
    )


def evaluate(doc: NetDocument, params: EvaluateParams, progress: Progress) -> Result:
    """Task strings ranked by J = 1 - R + rho C (eqs. 1-7), as ``rtm evaluate``."""
    from backend.analysis.cost import evaluate_document

    progress("evaluate", 0)
    ev = evaluate_document(
        doc,
        rho=params.rho,
        cycle_bound=params.cycle_bound,
        policy=params.policy,
        probabilities=params.probabilities,
        max_strings=params.max_strings,
    )
    return EvaluateResult.model_validate(
        {
            "rho": ev.rho,
            "policy": ev.policy,
            "limit_reached": ev.language.limit_reached,
            "strings": [row.to_dict() for row in ev.strings],
            "best": ev.best.to_dict() if ev.best else None,
            "tasks": {
                place: {"R": f.reliability, "C": f.cost, "J": f.cost_function(ev.rho), "action": a}
                for place, (f, a) in ev.tasks.items()
            },
        }
    )


def learn(doc: NetDocument, params: LearnParams, progress: Progress) -> Result:
    """The learning scheme (eqs. 8-10) simulated per primitive task, as ``rtm learn``:
    the true R_i and C_i from eqs. (1)-(4), one seeded generator per task."""
    import numpy as np

    from backend.analysis.cost import all_action_figures, default_rho
    from backend.learning import ActionLearner, LearningError, simulate_task

    episodes, seed, exploration = params.episodes, params.seed, params.exploration
    figures = all_action_figures(doc)
    rho = params.rho
    if rho is None:
        rho = default_rho(f for fs in figures.values() for f in fs)
    seeds = np.random.SeedSequence(seed).spawn(max(1, len(figures)))
    tasks = {}
    for (place, figs), ss in zip(figures.items(), seeds, strict=False):
        progress(f"learn {place}", 0)
        try:
            learner = ActionLearner(
                place,
                [f.action for f in figs],
                [f.cost for f in figs],
                rho,
                exploration=exploration,
            )
        except LearningError as err:
            raise NetError(err.element or place, err.problem) from None
        curve = simulate_task(
            learner, [f.reliability for f in figs], episodes, np.random.default_rng(ss)
        )
        tasks[place] = {
            "optimal": min(figs, key=lambda f: f.figures.cost_function(rho)).action,
            "final_choice": learner.best_action(),
            "final": learner.to_dict(),
            "curve": [
                {
                    "episode": c.episode,
                    "probabilities": c.probabilities,
                    "estimates": c.estimates,
                }
                for c in curve
                if c.episode % max(1, episodes // 100) == 0 or c.episode == len(curve)
            ],
        }
    return LearnResult.model_validate(
        {"episodes": episodes, "seed": seed, "rho": rho, "tasks": tasks}
    )


def _gspn_errors(run: Callable[[], Result], max_states: int) -> Result:
    from backend.analysis.ctmc import CtmcError
    from backend.analysis.gspn_space import StateLimitReached

    try:
        return run()
    except StateLimitReached:
        raise NetError(
            "params.max_states", f"more than {max_states} reachable markings; raise the limit"
        ) from None
    except CtmcError as err:
        raise NetError("GSPN", str(err)) from None


def gspn(doc: NetDocument, params: GspnParams, progress: Progress) -> Result:
    """GSPN steady state (mean tokens, throughputs), as ``rtm gspn``."""
    from backend.analysis.gspn import analyze_steady_state

    progress("gspn", 0)

    def run() -> Result:
        res = analyze_steady_state(doc, max_states=params.max_states, tol=params.tol)
        return GspnResult.of(res)

    return _gspn_errors(run, params.max_states)


def reliability(doc: NetDocument, params: ReliabilityParams, progress: Progress) -> Result:
    """Task reliability, mean completion time and P(T <= t), as ``rtm reliability``."""
    from backend.analysis.gspn import analyze_reliability

    progress("reliability", 0)

    def run() -> Result:
        res = analyze_reliability(
            doc,
            params.deadlines,
            success=params.success,
            reliability=params.reliability,
            max_states=params.max_states,
        )
        return ReliabilityResult.of(res)

    return _gspn_errors(run, params.max_states)


ANALYSES: dict[str, Callable[[NetDocument, Any, Progress], Result]] = {
    "qualitative": qualitative,
    "coverability": coverability,
    "evaluate": evaluate,
    "learn": learn,
    "gspn": gspn,
    "reliability": reliability,
}


def run_analysis(
    kind: str, document: dict[str, JsonValue], params: dict[str, JsonValue], progress: Progress
) -> dict[str, JsonValue]:
    """Entry point of a job process (:mod:`backend.services.jobs`): the
    result as JSON data."""
    _lower_priority()
    checked: Params = parse_params(kind, params)
    return ANALYSES[kind](document_from_dict(document), checked, progress).model_dump(mode="json")

"""The analyses the service offers, as plain functions of a net document.

Each returns JSON-ready data. They run inside job processes
(:mod:`backend.services.jobs`), never in the web server's process, so a long
analysis cannot hold the server's interpreter.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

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


def qualitative(doc: NetDocument, params: dict[str, Any], progress: Progress) -> dict[str, Any]:
    from backend.analysis.report import DEFAULT_MAX_STATES, qualitative_report

    max_states = _int(params, "max_states", DEFAULT_MAX_STATES, 1, 1_000_000_000)
    return qualitative_report(doc, max_states=max_states, progress=progress).figures


def coverability(doc: NetDocument, params: dict[str, Any], progress: Progress) -> dict[str, Any]:
    """The coverability tree as a graph the editor can draw."""
    from backend.analysis.coverability import coverability_tree

    max_nodes = _int(params, "max_nodes", 20_000, 1, 1_000_000_000)
    progress("coverability", 0)
    tree = coverability_tree(CompiledNet.from_net(doc.net), max_nodes=max_nodes)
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
    return {
        "nodes": nodes,
        "edges": edges,
        "omega_places": list(tree.omega_places),
        "bounded": tree.bounded,
        "complete": tree.complete,
        "approximate": tree.approximate,
        "notes": list(tree.notes),
    }


def _is_number(v: object) -> bool:
    """A JSON number (a bool is an int in Python, not a number here)."""
    return isinstance(v, int | float) and not isinstance(v, bool)


def _int(params: dict[str, Any], key: str, default: int, low: int, high: int) -> int:
    v = params.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= high:
        raise NetError(f"params.{key}", f"must be an integer in [{low}, {high}], got {v!r}")
    return v


def _num(params: dict[str, Any], key: str, default: float | None, low: float = 0.0) -> float | None:
    v = params.get(key, default)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < low:
        raise NetError(f"params.{key}", f"must be a finite number >= {low}, got {v!r}")
    return float(v)


def evaluate(doc: NetDocument, params: dict[str, Any], progress: Progress) -> dict[str, Any]:
    """Task strings ranked by J = 1 - R + rho C (eqs. 1-7), as ``rtm evaluate``.

    params: rho, cycle_bound, max_strings, policy (best | learned) and, for
    learned, probabilities {task: {action: p}}.
    """
    from backend.analysis.cost import evaluate_document

    progress("evaluate", 0)
    policy = params.get("policy", "best")
    probabilities = params.get("probabilities")
    if probabilities is not None and not (
        isinstance(probabilities, dict)
        and all(
            isinstance(row, dict) and all(_is_number(p) for p in row.values())
            for row in probabilities.values()
            if row is not None
        )
    ):
        raise NetError("params.probabilities", "must be {task: {action: probability}}")
    ev = evaluate_document(
        doc,
        rho=_num(params, "rho", None),
        cycle_bound=_int(params, "cycle_bound", 2, 0, 50),
        policy=policy,
        probabilities=probabilities,
        max_strings=_int(params, "max_strings", 10_000, 1, 1_000_000),
    )
    return {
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


def learn(doc: NetDocument, params: dict[str, Any], progress: Progress) -> dict[str, Any]:
    """The learning scheme (eqs. 8-10) simulated per primitive task, as ``rtm learn``:
    the true R_i and C_i from eqs. (1)-(4), one seeded generator per task."""
    import numpy as np

    from backend.analysis.cost import all_action_figures, default_rho
    from backend.learning import ActionLearner, LearningError, simulate_task

    episodes = _int(params, "episodes", 200, 1, 100_000)
    seed = _int(params, "seed", 0, 0, 2**63 - 1)
    figures = all_action_figures(doc)
    rho = _num(params, "rho", None)
    if rho is None:
        rho = default_rho(f for fs in figures.values() for f in fs)
    exploration = _num(params, "exploration", 1.0)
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
    return {"episodes": episodes, "seed": seed, "rho": rho, "tasks": tasks}


def _gspn_errors(run: Callable[[], dict[str, Any]], max_states: int) -> dict[str, Any]:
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


def gspn(doc: NetDocument, params: dict[str, Any], progress: Progress) -> dict[str, Any]:
    """GSPN steady state (mean tokens, throughputs), as ``rtm gspn``."""
    from backend.analysis.gspn import analyze_steady_state

    max_states = _int(params, "max_states", 200_000, 1, 10_000_000)
    tol = _num(params, "tol", 1e-10, 1e-300) or 1e-10
    progress("gspn", 0)

    def run() -> dict[str, Any]:
        res = analyze_steady_state(doc, max_states=max_states, tol=tol)
        return {
            "tangible_markings": res.tangible_markings,
            "vanishing_markings": res.vanishing_markings,
            "mean_tokens": res.mean_tokens,
            "throughput": res.throughput,
            "residual": res.residual,
            "method": res.method,
            "iterations": res.iterations,
        }

    return _gspn_errors(run, max_states)


def reliability(doc: NetDocument, params: dict[str, Any], progress: Progress) -> dict[str, Any]:
    """Task reliability, mean completion time and P(T <= t), as ``rtm reliability``.

    params: deadlines [s], success {place: n}, reliability {P-timed place: R}, max_states.
    """
    from backend.analysis.gspn import analyze_reliability

    max_states = _int(params, "max_states", 200_000, 1, 10_000_000)
    deadlines = params.get("deadlines", [])
    if not isinstance(deadlines, list) or not all(
        isinstance(t, int | float) and not isinstance(t, bool) for t in deadlines
    ):
        raise NetError("params.deadlines", "must be a list of times in seconds")
    success = params.get("success")
    if success is not None and not (
        isinstance(success, dict)
        and all(isinstance(v, int) and not isinstance(v, bool) for v in success.values())
    ):
        raise NetError("params.success", "must be {place: tokens}")
    rel = params.get("reliability")
    if rel is not None and not (isinstance(rel, dict) and all(map(_is_number, rel.values()))):
        raise NetError("params.reliability", "must be {name: probability}")
    progress("reliability", 0)

    def run() -> dict[str, Any]:
        res = analyze_reliability(
            doc, deadlines, success=success, reliability=rel, max_states=max_states
        )
        return {
            "p_success": res.p_success,
            "p_failure": res.p_failure,
            "mean_time": res.mean_time if math.isfinite(res.mean_time) else None,
            "cdf": [{"t": t, "p": p} for t, p in res.cdf],
            "cdf_success": [{"t": t, "p": p} for t, p in res.cdf_success],
            "tangible_markings": res.tangible_markings,
            "vanishing_markings": res.vanishing_markings,
        }

    return _gspn_errors(run, max_states)


ANALYSES: dict[str, Callable[[NetDocument, dict[str, Any], Progress], dict[str, Any]]] = {
    "qualitative": qualitative,
    "coverability": coverability,
    "evaluate": evaluate,
    "learn": learn,
    "gspn": gspn,
    "reliability": reliability,
}


# The parameters each analysis reads: any other key is refused, so a typo
# (``max_state``) is an error naming it rather than a silent default.
PARAMS: dict[str, frozenset[str]] = {
    "qualitative": frozenset({"max_states"}),
    "coverability": frozenset({"max_nodes"}),
    "evaluate": frozenset({"rho", "cycle_bound", "max_strings", "policy", "probabilities"}),
    "learn": frozenset({"episodes", "seed", "rho", "exploration"}),
    "gspn": frozenset({"max_states", "tol"}),
    "reliability": frozenset({"deadlines", "success", "reliability", "max_states"}),
}


def run_analysis(
    kind: str, document: dict[str, Any], params: dict[str, Any], progress: Progress
) -> dict[str, Any]:
    """Entry point of a job process (:mod:`backend.services.jobs`)."""
    _lower_priority()
    if kind not in ANALYSES:
        raise NetError(
            "kind", f"unknown analysis {kind!r}; choose one of {', '.join(sorted(ANALYSES))}"
        )
    unknown = sorted(set(params) - PARAMS[kind])
    if unknown:
        raise NetError(
            f"params.{unknown[0]}",
            f"unknown parameter of {kind}; its parameters are {', '.join(sorted(PARAMS[kind]))}",
        )
    return ANALYSES[kind](document_from_dict(document), params, progress)

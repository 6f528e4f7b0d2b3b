"""Analyses of a compiled net: qualitative (reachability, coverability,
properties, invariants, conflicts, the report), the task language with
reliability and cost (paper III), and GSPN (paper II.C).

The public names are re-exported here lazily (PEP 562): importing one
analysis does not import the others' dependencies.
"""

from __future__ import annotations

from backend.petri.lazy_exports import lazy_exports

_EXPORTS: dict[str, tuple[str, ...]] = {
    "reachability": ("StateSpace", "StateLimitReached", "explore", "find_state"),
    "properties": (
        "IncompleteStateSpace",
        "place_bounds",
        "dead_states",
        "shortest_path",
        "liveness_levels",
        "home_states",
        "reversibility",
    ),
    "coverability": (
        "NodeClass",
        "CoverabilityNode",
        "CoverabilityTree",
        "CoverabilityGraph",
        "coverability_tree",
        "coverability_graph",
        "place_bounds_from_tree",
    ),
    "invariants": (
        "Semiflows",
        "p_semiflows",
        "t_semiflows",
        "minimal_semiflows",
        "covered_by_p_semiflows",
        "place_bounds_from_p_semiflows",
    ),
    "conflicts": ("ConflictSet", "conflict_sets"),
    "report": ("QualitativeReport", "qualitative_report"),
    "reduction": ("ReducedNet", "reduce_concurrency"),
    "language": (
        "Language",
        "TaskString",
        "Symbol",
        "Seq",
        "Par",
        "Macro",
        "text",
        "generate_language",
    ),
    "cost": (
        "Evaluation",
        "Figures",
        "ActionFigures",
        "action_figures",
        "task_action_figures",
        "all_action_figures",
        "default_rho",
        "cost_function",
        "propagate",
        "task_figures",
        "evaluate_document",
    ),
    "gspn_model": ("GspnError", "GspnModel", "build_model"),
    "gspn": (
        "TimelessTrap",
        "NotErgodic",
        "TangibleCTMC",
        "tangible_ctmc",
        "SteadyStateResult",
        "analyze_steady_state",
        "transient_mean_tokens",
        "ReliabilityResult",
        "analyze_reliability",
    ),
    "ctmc": ("CtmcError", "generator", "residual", "steady_state", "transient", "absorption"),
    "simulate": ("Estimate", "simulate_steady", "simulate_task", "simulate_transient"),
}
__all__, __getattr__, __dir__ = lazy_exports("backend.analysis", _EXPORTS)

"""``rtm analyze FILE [--json] [--max-states N] [--graph OUT.dot|OUT.graphml]``:
the qualitative report, and with ``--graph`` the reachability graph written
for Graphviz (.dot, .gv) or yEd / Gephi (.graphml).

Exit codes: 0 done, 2 bad input (message on stderr), 3 state limit reached
(partial figures are still printed, with ``"partial": true``).
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
import time

from backend.analysis.catalogue import QualitativeParams, QualitativeResult
from backend.commands._common import EXIT_LIMIT, EXIT_OK, UsageError, load_document, print_json
from backend.commands._options import add_state_space_command, params_from_args

SUMMARY = "qualitative analysis: boundedness, liveness, reversibility, invariants, conflicts"
DESCRIPTION = "Qualitative analysis of a .pnml or .json net (paper II.D)."


def register(sub: argparse._SubParsersAction) -> None:
    p = add_state_space_command(sub, "analyze", SUMMARY, DESCRIPTION, QualitativeParams)
    p.add_argument(
        "--graph",
        metavar="OUT",
        help="also write the reachability graph (up to --max-states markings) to OUT: "
        ".dot or .gv for Graphviz, .graphml for yEd or Gephi",
    )
    p.set_defaults(func=run)


GRAPH_FORMATS = {".dot": "dot", ".gv": "dot", ".graphml": "graphml"}


def write_graph(doc, out: str, max_states: int) -> None:
    """The reachability graph of ``doc`` written to ``out`` atomically (temp file + rename)."""
    from pathlib import Path

    from backend.analysis.reachability_graph import reachability_graph, to_dot, to_graphml

    path = Path(out)
    kind = GRAPH_FORMATS.get(path.suffix.lower())
    if kind is None:
        raise UsageError(f"--graph {out}: the file must end in .dot, .gv or .graphml")
    if not path.parent.is_dir():
        raise UsageError(f"--graph {out}: no folder {path.parent}")
    graph = reachability_graph(doc, max_states=max_states)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(to_dot(graph) if kind == "dot" else to_graphml(graph), encoding="utf-8")
    tmp.replace(path)


class _Progress:
    """A one-line progress indicator on stderr, for terminals (or RTM_PROGRESS=1)."""

    def __init__(self) -> None:
        self.enabled = sys.stderr.isatty() or os.environ.get("RTM_PROGRESS") == "1"
        self.start = time.monotonic()
        self.last = 0.0
        self.shown = False

    def __call__(self, stage: str, n: int) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self.last < 0.2 and n:
            return
        self.last = now
        count = f" {n:,} markings" if n else ""
        sys.stderr.write(f"\r[rtm] {stage}:{count} ({now - self.start:.1f} s)\x1b[K")
        sys.stderr.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()


def run(args: argparse.Namespace) -> int:
    from backend.analysis.report import qualitative_report

    params = params_from_args(QualitativeParams, args)
    doc = load_document(args.file)
    if args.graph:
        write_graph(doc, args.graph, params.max_states)
    progress = _Progress()
    try:
        report = qualitative_report(
            doc,
            max_states=params.max_states,
            progress=progress,
            started=getattr(args, "early_search", None),
        )
    finally:
        progress.close()
    if args.json:
        print_json(report.figures)
    else:
        print(render_text(args.file, QualitativeResult.model_validate(report.figures)))
    return EXIT_LIMIT if report.partial else EXIT_OK


_FLOW_TERMS_SHOWN = 40  # a ring's one semiflow has a term per place


def _fmt_flow(flow: dict[str, int]) -> str:
    terms = [
        f"{c}*{k}" if c != 1 else k for k, c in itertools.islice(flow.items(), _FLOW_TERMS_SHOWN)
    ]
    more = len(flow) - len(terms)
    return " + ".join(terms) + (f" + ... (+{more} terms)" if more else "")


def render_text(name: str, f: QualitativeResult) -> str:
    """The figures of ``rtm analyze`` for a terminal; ``?`` where unknown."""
    lines = [f"{name}: {f.places} places, {f.transitions} transitions"]
    if f.partial:
        lines.append("PARTIAL: the state limit was reached; figures marked ? are unknown")

    def yn(v: object) -> str:
        return "?" if v is None else ("yes" if v else "no")

    def known(v: object) -> str:
        return "?" if v is None else str(v)

    lines.append(f"  bounded           {yn(f.bounded)}")
    lines.append(f"  safe              {yn(f.safe)}")
    if f.place_bounds:
        lines.append(f"  max tokens        {f.max_tokens_in_marking}")
        if f.omega_places:
            lines.append(f"  unbounded places  {', '.join(f.omega_places)}")
    lines.append(f"  reachable         {known(f.reachable_markings)}")
    lines.append(f"  coverability tree {f.coverability_nodes} nodes")
    lines.append(f"  deadlocks         {known(f.deadlock_markings)}")
    if f.deadlock_trace is not None:
        lines.append(f"    e.g. after      {' '.join(f.deadlock_trace) or '(the initial marking)'}")
    lines.append(f"  live              {yn(f.live)}")
    lines.append(f"  reversible        {yn(f.reversible)}")
    if f.home_markings is not None:
        lines.append(f"  home markings     {f.home_markings}")
    by_level: dict[str, list[str]] = {}
    for t, lvl in (f.transition_liveness or {}).items():
        by_level.setdefault(lvl or "undecided", []).append(t)
    for lvl in ("dead", "L1", "L2", "L3", "live", "undecided"):
        if lvl in by_level:
            names = by_level[lvl]
            shown = ", ".join(names[:12]) + (
                f" ... (+{len(names) - 12})" if len(names) > 12 else ""
            )
            lines.append(f"    {lvl:<9} {shown}")
    if f.semiflow_method == "flow_basis":
        lines.append("  semiflows from    an integer flow basis (not every minimal semiflow)")
    lines.append(f"  P-semiflows       {len(f.p_semiflows)}")
    for flow in f.p_semiflows[:8]:
        lines.append(f"    {_fmt_flow(flow)}")
    lines.append(f"  T-semiflows       {len(f.t_semiflows)}")
    for flow in f.t_semiflows[:8]:
        lines.append(f"    {_fmt_flow(flow)}")
    lines.append(f"  conflicts         {len(f.conflicts)}")
    for c in f.conflicts[:12]:
        status = "exclusive" if c.exclusive else "NOT exclusive"
        lines.append(f"    {c.place}: {', '.join(c.transitions)} ({status})")
        if c.witness:
            lines.append(f"      witness: {c.witness.model_dump(exclude_unset=True)}")
    for note in f.notes:
        lines.append(f"  note: {note}")
    return "\n".join(lines)

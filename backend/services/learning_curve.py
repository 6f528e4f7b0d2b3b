"""The learning curve of a primitive task across the runs of a net: p
(eq. 9) and R_hat (eq. 8) of every alternative at each selection, read
from the ``selection`` of the ``dispatched`` records (what the learner held
at that draw), oldest run first, with where each run starts.

No second learner is replayed: the records say what the shared learner
held, so a reset of the learning or a changed revision shows as it happened.
"""

from __future__ import annotations

import json

from pydantic import BaseModel, Field

from backend.store import Store

MAX_POINTS = 20_000


class CurvePoint(BaseModel):
    """One selection: the learner's state at the draw and what was drawn."""

    run_id: str
    seq: int
    step: int = Field(description="n = sum of trials at the draw")
    action: str
    draw: str = Field(description="exploration | probability")
    probabilities: dict[str, float]
    estimates: dict[str, float]


class RunStart(BaseModel):
    run_id: str
    point: int = Field(description="index of the run's first point")
    step: int


class LearningCurve(BaseModel):
    net_id: str
    task: str
    points: list[CurvePoint]
    run_starts: list[RunStart]
    truncated: bool = Field(description="only the newest points are listed")


def learning_curve(store: Store, net_id: str, task: str, limit: int = 5000) -> LearningCurve:
    """The curve of ``task`` over every run of ``net_id`` (the newest ``limit`` points)."""
    store.get_net(net_id)  # 404 for an unknown net
    limit = max(1, min(limit, MAX_POINTS))
    rows = store._query(
        "SELECT r.run_id AS run_id, r.seq AS seq, r.record AS record FROM run_records r "
        "JOIN runs ON runs.id = r.run_id WHERE runs.net_id = ? AND r.type = 'dispatched' "
        "ORDER BY runs.created_at, r.run_id, r.seq",
        (net_id,),
    )
    points: list[CurvePoint] = []
    for row in rows:
        rec = json.loads(row["record"])
        sel = rec.get("selection") or {}
        if rec.get("place") != task or sel.get("policy") != "learned" or "estimates" not in sel:
            continue
        points.append(
            CurvePoint(
                run_id=row["run_id"],
                seq=row["seq"],
                step=sel["steps"],
                action=rec["action"],
                draw=sel["draw"],
                probabilities=sel["probabilities"],
                estimates=sel["estimates"],
            )
        )
    truncated = len(points) > limit
    points = points[-limit:]
    starts: list[RunStart] = []
    for i, pt in enumerate(points):
        if not starts or starts[-1].run_id != pt.run_id:
            starts.append(RunStart(run_id=pt.run_id, point=i, step=pt.step))
    return LearningCurve(
        net_id=net_id, task=task, points=points, run_starts=starts, truncated=truncated
    )

"""Learned estimates and selection probabilities per primitive task and action."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query

from backend.api.deps import ServicesDep
from backend.services.learning_curve import MAX_POINTS, LearningCurve
from backend.services.learning_policy import LearningView

router = APIRouter(prefix="/api", tags=["learning"])


@router.get("/nets/{net_id}/learning")
async def net_learning(net_id: str, services: ServicesDep) -> LearningView:
    """Per primitive task: steps, the best action and, per action, the
    a-priori R, C, J and the learned R_hat, J_hat, trials, errors, p (eqs. 8-10).

    Async, so the learners are read on the event loop that updates them,
    never halfway through an update."""
    return services.runs.learning(net_id)


@router.delete("/nets/{net_id}/learning")
async def reset_net_learning(net_id: str, services: ServicesDep) -> LearningView:
    """Forget what the runs of ``net_id`` learned, for a fresh experiment:
    every primitive task's learner starts again from its initial state
    (paper III.C: R_hat = 1, uniform p, n = 0), in memory and in the store.
    404 for an unknown net; 409 while one of its runs is running or paused
    (its learner is in use). Returns the fresh learning view.

    Async, so it runs on the event loop that also applies the runs' updates
    (eqs. 8-10) and never interleaves with one."""
    return services.runs.reset_learning(net_id)


@router.get("/nets/{net_id}/learning/curve")
def net_learning_curve(
    net_id: str,
    task: str,
    services: ServicesDep,
    limit: Annotated[int, Query(ge=1, le=MAX_POINTS)] = 5000,
) -> LearningCurve:
    """p (eq. 9) and R_hat (eq. 8) of each action of ``task`` at every
    selection across the net's runs (from the dispatch records), with the
    point where each run starts."""
    return services.runs.learning_curve(net_id, task, limit)

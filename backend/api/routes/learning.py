"""Learned estimates and selection probabilities per primitive task and action."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from backend.api.deps import ServicesDep

router = APIRouter(prefix="/api", tags=["learning"])


@router.get("/nets/{net_id}/learning")
async def net_learning(net_id: str, services: ServicesDep) -> dict[str, Any]:
    """Per primitive task: steps, the best action and, per action, the
    a-priori R, C, J and the learned R_hat, J_hat, trials, errors, p (eqs. 8-10).

    Async, so the learners are read on the event loop that updates them,
    never halfway through an update."""
    return services.runs.learning(net_id)


@router.delete("/nets/{net_id}/learning")
async def reset_net_learning(net_id: str, services: ServicesDep) -> dict[str, Any]:
    """Forget what the runs of ``net_id`` learned, for a fresh experiment:
    every primitive task's learner starts again from its initial state
    (paper III.C: R_hat = 1, uniform p, n = 0), in memory and in the store.
    404 for an unknown net; 409 while one of its runs is running or paused
    (its learner is in use). Returns the fresh learning view.

    Async, so it runs on the event loop that also applies the runs' updates
    (eqs. 8-10) and never interleaves with one."""
    return services.runs.reset_learning(net_id)

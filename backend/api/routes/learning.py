"""Learned estimates and selection probabilities per primitive task and action."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from backend.api.deps import ServicesDep
from backend.petri.document import document_from_dict
from backend.services import ApiError
from backend.services.runs_state import LIVE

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
    rec = services.store.get_net(net_id)
    live = [r["id"] for r in services.runs.list(net_id) if r["state"] in LIVE]
    if live:
        raise ApiError(
            409,
            "conflict",
            f"net {net_id}: run {', '.join(live)} is live; stop it before resetting the learning",
            element=f"net {net_id}",
        )
    learners = services.runs.learners_for(net_id, document_from_dict(rec.document))
    learners.reset()
    for owner, task, state in learners.take_dirty():
        services.store.save_learned(owner, task, state)
    return services.runs.learning(net_id)

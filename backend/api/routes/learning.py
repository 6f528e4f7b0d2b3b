"""Learned estimates and selection probabilities per primitive task and action."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from backend.api.deps import ServicesDep

router = APIRouter(prefix="/api", tags=["learning"])


@router.get("/nets/{net_id}/learning")
def net_learning(net_id: str, services: ServicesDep) -> dict[str, Any]:
    """Per primitive task: steps, the best action and, per action, the
    a-priori R, C, J and the learned R_hat, J_hat, trials, errors, p (eqs. 8-10)."""
    return services.runs.learning(net_id)

"""Conformance of runs or of an uploaded XES log against a net (token replay)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Body
from pydantic import BaseModel, ConfigDict, Field

from backend.api.deps import ServicesDep
from backend.services.conformance import ConformancePublic

router = APIRouter(tags=["analysis"])


class ConformanceRequest(BaseModel):
    """What to replay: an XES log, or stored runs of the net (default: all of them)."""

    model_config = ConfigDict(extra="forbid")

    xes: str | None = Field(default=None, description="an XES event log (IEEE 1849-2016)")
    run_ids: list[str] | None = Field(
        default=None, max_length=10_000, description="stored runs of this net (default: all)"
    )
    final_marking: dict[str, int] | None = Field(
        default=None,
        description="consumed at the end of every trace; default: the one reachable marking "
        "satisfying the goal marking, else the one reachable dead marking",
    )


ConformanceBody = Annotated[ConformanceRequest | None, Body()]


@router.post("/api/nets/{net_id}/analysis/conformance", response_model=ConformancePublic)
async def conformance(
    net_id: str, services: ServicesDep, body: ConformanceBody = None
) -> ConformancePublic:
    """Token-based replay (van der Aalst, Process Mining, 2016, sec. 8.2): fitness
    per trace and overall, failing transitions and places (docs/service.md)."""
    request = body or ConformanceRequest()
    return await services.conformance.check(
        net_id, request.xes, request.run_ids, request.final_marking
    )

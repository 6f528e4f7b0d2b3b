"""Series of runs in the service: create, view, list, stop."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Body
from pydantic import BaseModel, ConfigDict, Field

from backend.api.deps import ServicesDep
from backend.services.series import SeriesCreate, SeriesState, SeriesView

router = APIRouter(prefix="/api", tags=["series"])

WHO = "api"


class SeriesStop(BaseModel):
    model_config = ConfigDict(extra="forbid")

    reason: str = Field(default="", max_length=2000)


@router.post("/series", status_code=201)
async def create_series(body: SeriesCreate, services: ServicesDep) -> SeriesView:
    """N runs of the net one after another, driven by the service (it goes
    on when the client leaves, and after a restart). The first run is made
    at once, so a run the service would refuse is refused here (422/409)."""
    return await services.series.create(body)


@router.get("/series")
def list_series(
    services: ServicesDep, net_id: str | None = None, state: SeriesState | None = None
) -> list[SeriesView]:
    return services.series.list(net_id, state.value if state else None)


@router.get("/series/{series_id}")
def get_series(series_id: str, services: ServicesDep) -> SeriesView:
    """The series, its state and its runs so far, in order."""
    return services.series.view(series_id)


@router.post("/series/{series_id}/stop")
async def stop_series(
    series_id: str, services: ServicesDep, body: Annotated[SeriesStop | None, Body()] = None
) -> SeriesView:
    """No further run; the current one is stopped. 409 when already ended."""
    return services.series.stop(series_id, WHO, body.reason if body else "")

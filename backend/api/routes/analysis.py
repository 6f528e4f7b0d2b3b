"""Analyses: synchronous reports (run in a job process and awaited) and
background jobs with progress and cancel.

One ``POST /api/nets/{id}/analysis/{kind}`` route per kind of the catalogue
(``backend/analysis/catalogue.py``, through the service), each with its parameter model as the
body and its result model as the response, so OpenAPI documents every
parameter and every result.
"""

from __future__ import annotations

import inspect
from collections.abc import Awaitable, Callable
from typing import Annotated

from fastapi import APIRouter, Body
from fastapi.concurrency import run_in_threadpool

from backend.api.deps import ServicesDep
from backend.services import Services
from backend.services.analysis_jobs import (
    PARAMS,
    RESULTS,
    SYNC_TIMEOUT_S,
    JobRequest,
    JobView,
    Params,
    Result,
)

router = APIRouter(prefix="/api", tags=["analysis"])


def _analysis_route(kind: str) -> Callable[..., Awaitable[Result]]:
    model = PARAMS[kind]

    async def endpoint(net_id: str, services: Services, params: Params) -> Result:
        return await run_in_threadpool(services.analyses.run, net_id, kind, params, SYNC_TIMEOUT_S)

    # FastAPI reads the body model from the signature; one signature per kind.
    endpoint.__signature__ = inspect.Signature(  # type: ignore[attr-defined]
        [
            inspect.Parameter("net_id", inspect.Parameter.POSITIONAL_OR_KEYWORD, annotation=str),
            inspect.Parameter(
                "services", inspect.Parameter.POSITIONAL_OR_KEYWORD, annotation=ServicesDep
            ),
            inspect.Parameter(
                "params",
                inspect.Parameter.POSITIONAL_OR_KEYWORD,
                annotation=Annotated[model, Body()],
                default=model(),
            ),
        ]
    )
    endpoint.__name__ = f"analysis_{kind}"
    endpoint.__doc__ = model.__doc__
    return endpoint


for _kind in PARAMS:
    router.add_api_route(
        f"/nets/{{net_id}}/analysis/{_kind}",
        _analysis_route(_kind),
        methods=["POST"],
        response_model=RESULTS[_kind],
        summary=f"{_kind} analysis",
    )


@router.get("/nets/{net_id}/analysis/coverability", response_model=RESULTS["coverability"])
async def coverability(
    net_id: str, services: ServicesDep, max_nodes: int = PARAMS["coverability"]().max_nodes
) -> Result:
    return await run_in_threadpool(
        services.analyses.run, net_id, "coverability", {"max_nodes": max_nodes}, SYNC_TIMEOUT_S
    )


@router.post("/nets/{net_id}/jobs", status_code=202)
def submit_job(net_id: str, body: Annotated[JobRequest, Body()], services: ServicesDep) -> JobView:
    return services.analyses.submit(net_id, body.params).public()


@router.get("/jobs/{job_id}")
def get_job(job_id: str, services: ServicesDep) -> JobView:
    return services.analyses.job(job_id).public()


@router.delete("/jobs/{job_id}")
def cancel_job(job_id: str, services: ServicesDep) -> JobView:
    return services.analyses.cancel(job_id).public()

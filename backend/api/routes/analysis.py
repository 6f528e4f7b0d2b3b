"""Analyses: synchronous reports (run in a job process and awaited) and
background jobs with progress and cancel."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body
from fastapi.concurrency import run_in_threadpool

from backend.api.deps import ServicesDep
from backend.api.schemas import JobRequest
from backend.services import ApiError
from backend.services.analyses import ANALYSES

router = APIRouter(prefix="/api", tags=["analysis"])

SYNC_TIMEOUT_S = 600.0


def _job_or_404(services, job_id: str):
    job = services.jobs.get(job_id)
    if job is None:
        raise ApiError(404, "not_found", f"job {job_id!r} not found", element=f"job {job_id}")
    return job


async def _run_and_wait(services, net_id: str, kind: str, params: dict[str, Any]) -> dict[str, Any]:
    if kind not in ANALYSES:
        raise ApiError(404, "not_found", f"unknown analysis {kind!r}", element="kind")
    rec = services.store.get_net(net_id)
    job = services.jobs.submit(kind, net_id, rec.document, params)
    await run_in_threadpool(services.jobs.wait, job, SYNC_TIMEOUT_S)
    if job.state.value == "done":
        return job.result
    if job.state.value == "failed" and job.error and job.error.get("code") == "bad_input":
        raise ApiError(
            422,
            "invalid",
            job.error.get("message", "bad input"),
            **{k: v for k, v in job.error.items() if k not in ("code", "message")},
        )
    if job.state.value == "running":
        services.jobs.cancel(job.id)
        raise ApiError(
            504,
            "timeout",
            f"{kind} analysis did not finish in {SYNC_TIMEOUT_S:.0f} s; use /api/nets/{net_id}/jobs",
        )
    raise ApiError(500, "analysis_error", (job.error or {}).get("message", "analysis failed"))


@router.post("/nets/{net_id}/analysis/{kind}")
async def run_analysis(
    net_id: str,
    kind: str,
    services: ServicesDep,
    params: Annotated[dict[str, Any] | None, Body()] = None,
) -> dict[str, Any]:
    return await _run_and_wait(services, net_id, kind, params or {})


@router.get("/nets/{net_id}/analysis/coverability")
async def coverability(
    net_id: str, services: ServicesDep, max_nodes: int = 20_000
) -> dict[str, Any]:
    return await _run_and_wait(services, net_id, "coverability", {"max_nodes": max_nodes})


@router.post("/nets/{net_id}/jobs", status_code=202)
def submit_job(net_id: str, body: JobRequest, services: ServicesDep) -> dict[str, Any]:
    if body.kind not in ANALYSES:
        raise ApiError(
            422,
            "invalid",
            f"unknown analysis kind {body.kind!r}; choose one of {', '.join(sorted(ANALYSES))}",
            element="kind",
        )
    rec = services.store.get_net(net_id)
    job = services.jobs.submit(body.kind, net_id, rec.document, body.params)
    return job.public()


@router.get("/jobs/{job_id}")
def get_job(job_id: str, services: ServicesDep) -> dict[str, Any]:
    return _job_or_404(services, job_id).public()


@router.delete("/jobs/{job_id}")
def cancel_job(job_id: str, services: ServicesDep) -> dict[str, Any]:
    _job_or_404(services, job_id)
    return services.jobs.cancel(job_id).public()

"""Exports of runs: XES and CSV event logs, MCAP recordings (streamed)."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Query, Request
from fastapi.responses import StreamingResponse

from backend.api.deps import ServicesDep
from backend.services.exports import Export

router = APIRouter(tags=["exports"])


def _response(export: Export, request: Request) -> StreamingResponse:
    headers = {"Content-Disposition": f'attachment; filename="{export.filename}"'}
    if export.next_offset is not None:
        url = request.url.include_query_params(offset=export.next_offset)
        headers["Link"] = f'<{url}>; rel="next"'
        headers["X-Next-Offset"] = str(export.next_offset)
    return StreamingResponse(export.chunks, media_type=export.media_type, headers=headers)


@router.get("/api/runs/{run_id}/export")
async def export_run(
    run_id: str,
    request: Request,
    services: ServicesDep,
    format: Literal["xes", "csv", "mcap"] = Query(default="xes"),
) -> StreamingResponse:
    """One run as an XES event log, CSV rows or an MCAP recording (docs/service.md)."""
    # On the event loop: a live run's pending records are flushed first.
    return _response(services.exports.run(run_id, format), request)


@router.get("/api/nets/{net_id}/runs/export")
async def export_net_runs(
    net_id: str,
    request: Request,
    services: ServicesDep,
    format: Literal["xes", "csv"] = Query(default="xes"),
    offset: int = Query(default=0, ge=0, le=10_000_000),
    limit: int = Query(default=100, ge=1, le=1000, description="runs per page"),
) -> StreamingResponse:
    """Every run of a net, one trace per run, oldest first, ``limit`` runs per
    page; a ``Link: <...>; rel="next"`` header points to the next page."""
    return _response(services.exports.net(net_id, format, offset, limit), request)

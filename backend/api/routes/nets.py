"""Nets: list, create, read, update, delete, history, restore, import, export, validate."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Body, Query, Request, Response
from fastapi.responses import JSONResponse
from pydantic import JsonValue

from backend.api.deps import ServicesDep
from backend.api.errors import ApiError
from backend.api.schemas import (
    ConditionCheck,
    NetSummary,
    NetUpdate,
    NetView,
    RestoreRequest,
    Revision,
    net_public,
    net_summary,
)
from backend.petri.errors import NetError
from backend.services import NetRecord
from backend.services.nets import ConditionReport, validate_condition

router = APIRouter(prefix="/api", tags=["nets"])


def _net(rec: NetRecord, status_code: int = 200) -> JSONResponse:
    """A NetView as JSON, the stored document passed through as it is: the
    route declares ``response_model=NetView`` for OpenAPI, while a document
    of thousands of elements is encoded once by json.dumps rather than
    walked by pydantic's serializer first (it was validated when written)."""
    summary = net_summary(rec).model_dump(mode="json")
    return JSONResponse({**summary, "document": rec.document}, status_code=status_code)


IMPORT_TYPES = {
    "application/xml",
    "text/xml",
    "application/pnml+xml",
    "application/json",
    "text/json",
}


@router.get("/nets")
def list_nets(services: ServicesDep) -> list[NetSummary]:
    return [net_summary(r) for r in services.nets.list()]


@router.post("/nets", status_code=201)
def create_net(services: ServicesDep, document: Annotated[dict[str, JsonValue], Body()]) -> NetView:
    return net_public(services.nets.create(document))


@router.post(
    "/nets/import",
    status_code=201,
    response_model=NetView,
    openapi_extra={
        "requestBody": {
            "required": True,
            "content": {
                "application/xml": {"schema": {"type": "string"}},
                "application/json": {"schema": {"type": "object"}},
            },
        }
    },
)
async def import_net(request: Request, services: ServicesDep) -> JSONResponse:
    body = await request.body()
    if not body.strip():
        raise NetError("body", "empty body: send a PNML or JSON net")
    media = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if media not in IMPORT_TYPES:
        raise ApiError(
            415,
            "unsupported_media_type",
            f"Content-Type {media or '(none)'}: send application/xml (PNML) or application/json",
            element="Content-Type",
        )
    return _net(services.nets.import_text(body, media), 201)


@router.get("/nets/{net_id}", response_model=NetView)
def get_net(
    net_id: str, services: ServicesDep, revision: int | None = Query(default=None, ge=1)
) -> JSONResponse:
    return _net(services.nets.get(net_id, revision))


@router.put("/nets/{net_id}", response_model=NetView)
def update_net(net_id: str, body: NetUpdate, services: ServicesDep) -> JSONResponse:
    return _net(services.nets.update(net_id, body.base_revision, body.document))


@router.delete("/nets/{net_id}", status_code=204)
def delete_net(net_id: str, services: ServicesDep) -> Response:
    services.nets.delete(net_id)
    return Response(status_code=204)


@router.get("/nets/{net_id}/history")
def net_history(net_id: str, services: ServicesDep) -> list[Revision]:
    return [Revision.model_validate(r) for r in services.nets.history(net_id)]


@router.post("/nets/{net_id}/restore", response_model=NetView)
def restore_net(net_id: str, body: RestoreRequest, services: ServicesDep) -> JSONResponse:
    return _net(services.nets.restore(net_id, body.revision))


@router.get("/nets/{net_id}/export")
def export_net(
    net_id: str, services: ServicesDep, format: str = Query(default="pnml", pattern="^(pnml|json)$")
) -> Response:
    text, media = services.nets.export(net_id, format)
    suffix = "pnml" if format == "pnml" else "json"
    return Response(
        content=text,
        media_type=media,
        headers={"Content-Disposition": f'attachment; filename="{net_id}.{suffix}"'},
    )


@router.post("/validate")
def validate_net(
    services: ServicesDep, document: Annotated[dict[str, JsonValue], Body()]
) -> JSONResponse:
    try:
        services.nets.validate(document)
    except NetError as err:
        return JSONResponse({"valid": False, "error": err.to_dict()})
    return JSONResponse({"valid": True, "error": None})


@router.post("/validate/condition", response_model_exclude_unset=True)
def check_condition(body: ConditionCheck) -> ConditionReport:
    return validate_condition(body.condition, body.events)

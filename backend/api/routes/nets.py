"""Nets: list, create, read, update, delete, history, restore, import, export, validate."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body, Query, Request, Response
from fastapi.responses import JSONResponse

from backend.api.deps import ServicesDep
from backend.api.errors import ApiError
from backend.api.schemas import ConditionCheck, NetUpdate, RestoreRequest, net_public, net_summary
from backend.petri.errors import NetError
from backend.services.nets import validate_condition

router = APIRouter(prefix="/api", tags=["nets"])

IMPORT_TYPES = {
    "application/xml",
    "text/xml",
    "application/pnml+xml",
    "application/json",
    "text/json",
}


@router.get("/nets")
def list_nets(services: ServicesDep) -> list[dict[str, Any]]:
    return [net_summary(r) for r in services.nets.list()]


@router.post("/nets", status_code=201)
def create_net(
    services: ServicesDep, document: Annotated[dict[str, Any], Body()]
) -> dict[str, Any]:
    return net_public(services.nets.create(document))


@router.post(
    "/nets/import",
    status_code=201,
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
async def import_net(request: Request, services: ServicesDep) -> dict[str, Any]:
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
    rec = services.nets.import_text(body, media)
    return net_public(rec)


@router.get("/nets/{net_id}")
def get_net(
    net_id: str, services: ServicesDep, revision: int | None = Query(default=None, ge=1)
) -> dict[str, Any]:
    return net_public(services.nets.get(net_id, revision))


@router.put("/nets/{net_id}")
def update_net(net_id: str, body: NetUpdate, services: ServicesDep) -> dict[str, Any]:
    return net_public(services.nets.update(net_id, body.base_revision, body.document))


@router.delete("/nets/{net_id}", status_code=204)
def delete_net(net_id: str, services: ServicesDep) -> Response:
    services.nets.delete(net_id)
    return Response(status_code=204)


@router.get("/nets/{net_id}/history")
def net_history(net_id: str, services: ServicesDep) -> list[dict[str, Any]]:
    return services.nets.history(net_id)


@router.post("/nets/{net_id}/restore")
def restore_net(net_id: str, body: RestoreRequest, services: ServicesDep) -> dict[str, Any]:
    return net_public(services.nets.restore(net_id, body.revision))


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
    services: ServicesDep, document: Annotated[dict[str, Any], Body()]
) -> JSONResponse:
    try:
        services.nets.validate(document)
    except NetError as err:
        return JSONResponse({"valid": False, "error": err.to_dict()})
    return JSONResponse({"valid": True, "error": None})


@router.post("/validate/condition")
def check_condition(body: ConditionCheck) -> dict[str, Any]:
    return validate_condition(body.condition, body.events)

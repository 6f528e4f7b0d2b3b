"""One JSON error shape for every failure: ``{"error": {"code", "message", ...}}``.

This is the one place that decides HTTP status codes: the services raise
domain errors (:mod:`backend.services.errors`, the store's NotFound and
RevisionConflict, NetError for bad input) and :data:`STATUS` maps each class
to its code.
"""

from __future__ import annotations

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import JsonValue
from starlette.exceptions import HTTPException as StarletteHTTPException

from backend.petri.errors import NetError
from backend.services import (
    Failed,
    NotFound,
    Refused,
    RevisionConflict,
    ServiceError,
    StateConflict,
    StoreError,
    TimedOut,
    Unavailable,
)

STATUS: dict[type[ServiceError], int] = {
    StateConflict: 409,
    Refused: 409,
    Unavailable: 503,
    TimedOut: 504,
    Failed: 500,
}


class ApiError(ServiceError):
    """An error of the HTTP layer itself (a Content-Type the route cannot
    read), with its status code; services never raise it."""

    def __init__(self, status: int, code: str, message: str, **extra: JsonValue) -> None:
        super().__init__(message, code=code, **extra)
        self.status = status


def status_of(exc: ServiceError) -> int:
    if isinstance(exc, ApiError):
        return exc.status
    return next((code for cls, code in STATUS.items() if isinstance(exc, cls)), 500)


def error_body(code: str, message: str, **extra: JsonValue) -> dict[str, JsonValue]:
    """The one error shape: ``{"error": {"code", "message", ...extra}}``."""
    return {"error": {"code": code, "message": message, **extra}}


def _net_error_response(exc: NetError) -> JSONResponse:
    return JSONResponse(status_code=422, content={"error": {"code": "invalid", **exc.to_dict()}})


def install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(NetError)
    async def _net_error(request: Request, exc: NetError) -> JSONResponse:
        return _net_error_response(exc)

    @app.exception_handler(NotFound)
    async def _not_found(request: Request, exc: NotFound) -> JSONResponse:
        return JSONResponse(
            status_code=404,
            content=error_body("not_found", str(exc), element=f"{exc.kind} {exc.ident}"),
        )

    @app.exception_handler(RevisionConflict)
    async def _conflict(request: Request, exc: RevisionConflict) -> JSONResponse:
        from backend.api.deps import get_services

        current = get_services(request).nets.get(exc.net_id)
        from backend.api.schemas import net_public

        return JSONResponse(
            status_code=409,
            content={
                **error_body("revision_conflict", str(exc), element=f"net {exc.net_id}"),
                "current_revision": exc.current,
                "current": net_public(current).model_dump(mode="json"),
            },
        )

    @app.exception_handler(StoreError)
    async def _store_error(request: Request, exc: StoreError) -> JSONResponse:
        return JSONResponse(status_code=409, content=error_body("conflict", str(exc)))

    @app.exception_handler(ServiceError)
    async def _service_error(request: Request, exc: ServiceError) -> JSONResponse:
        return JSONResponse(status_code=status_of(exc), content={"error": exc.to_dict()})

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        errs = exc.errors()
        for err in errs:  # a model's own NetError (an analysis parameter) as such
            cause = (err.get("ctx") or {}).get("error")
            if isinstance(cause, NetError):
                return _net_error_response(cause)
        first = errs[0] if errs else {"loc": (), "msg": "invalid request"}
        loc = ".".join(str(x) for x in first.get("loc", ()))
        return JSONResponse(
            status_code=422,
            content=error_body(
                "invalid_request",
                f"{loc}: {first.get('msg')}",
                element=loc,
                problem=str(first.get("msg")),
            ),
        )

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        code = {404: "not_found", 405: "method_not_allowed", 413: "too_large"}.get(
            exc.status_code, "http_error"
        )
        return JSONResponse(status_code=exc.status_code, content=error_body(code, str(exc.detail)))

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
        return JSONResponse(
            status_code=500,
            content=error_body("internal", f"unexpected {type(exc).__name__}: {exc}"),
        )

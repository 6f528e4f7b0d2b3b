"""The FastAPI application: REST under /api, websockets under /ws, the
frontend as static files at /."""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI
from fastapi.middleware.cors import CORSMiddleware
from fastapi.responses import JSONResponse
from fastapi.staticfiles import StaticFiles
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from backend import __version__
from backend.api.docs import install_docs
from backend.api.errors import error_body, install_error_handlers
from backend.api.routes import (
    analysis,
    conformance,
    exports,
    health,
    learning,
    nets,
    reachability_graph,
    runs,
    series,
    servers,
)
from backend.api.security import HostOriginGuard, TokenGuard
from backend.services import Services, Settings


class BodyLimit:
    """Refuse request bodies over ``limit`` bytes with 413, whether or not a
    Content-Length is sent (chunked bodies are counted as they arrive)."""

    def __init__(self, app: ASGIApp, limit: int) -> None:
        self.app = app
        self.limit = limit

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = dict(scope.get("headers") or []).get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.limit:
            await self._too_large(send)
            return
        seen = 0

        async def counted() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.limit:
                    raise _TooLarge
            return message

        try:
            await self.app(scope, counted, send)
        except _TooLarge:
            await self._too_large(send)

    async def _too_large(self, send: Send) -> None:
        response = JSONResponse(
            status_code=413,
            content=error_body("too_large", f"request body over the limit of {self.limit} bytes"),
        )
        await response({"type": "http"}, _empty_receive, send)


class _TooLarge(Exception):
    pass


async def _empty_receive() -> Message:
    return {"type": "http.request", "body": b"", "more_body": False}


def create_app(settings: Settings | None = None, services: Services | None = None) -> FastAPI:
    settings = settings or (services.settings if services else Settings())

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        own = services is None
        app.state.services = services or Services.open(settings)
        runs.get_hub(app)
        if own:
            # local processes and health probes belong to a served app only
            app.state.services.start_background()
        try:
            yield
        finally:
            if own:
                await app.state.services.stop_background()
                app.state.services.close()

    app = FastAPI(
        title="rtm",
        version=__version__,
        description="Petri net models of robotic tasks: nets, analyses, runs and operator control.",
        lifespan=lifespan,
        docs_url=None,  # served from the package by install_docs: no CDN
        redoc_url=None,
    )
    if services is not None:
        app.state.services = services
        runs.get_hub(app)
    install_error_handlers(app)
    install_docs(app)
    app.include_router(health.router)
    app.include_router(nets.router)
    app.include_router(analysis.router)
    app.include_router(conformance.router)
    app.include_router(reachability_graph.router)
    app.include_router(runs.router)
    app.include_router(learning.router)
    app.include_router(servers.router)
    app.include_router(series.router)
    app.include_router(exports.router)
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=list(settings.cors_origins),
            allow_methods=["*"],
            allow_headers=["*"],
        )
    app.add_middleware(TokenGuard, token=settings.api_token, reads=not settings.loopback)
    # outermost but the body limit: a foreign Host or Origin is refused
    # before the token is even looked at
    app.add_middleware(
        HostOriginGuard,
        host=settings.host,
        allowed_hosts=settings.allowed_hosts,
        cors_origins=settings.cors_origins,
    )
    app.add_middleware(BodyLimit, limit=settings.max_body_bytes)
    if settings.frontend and (settings.frontend / "index.html").is_file():
        app.mount("/", StaticFiles(directory=settings.frontend, html=True), name="frontend")
    return app

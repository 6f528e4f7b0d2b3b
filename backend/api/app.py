"""The FastAPI application: REST under /api, websockets under /ws, the
frontend as static files at /."""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI
from fastapi.middleware.cors import CORSMiddleware
from fastapi.staticfiles import StaticFiles

from backend import __version__
from backend.api.bodies import BoundedBody
from backend.api.docs import install_docs
from backend.api.errors import install_error_handlers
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
from backend.api.ws_limits import WebsocketLimits
from backend.services import Services, Settings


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
    # The last added runs first: Host and Origin, then the token, then the
    # body is read (so no unauthorised client makes the service buffer one).
    app.add_middleware(BoundedBody, limit=settings.max_body_bytes)
    app.add_middleware(
        WebsocketLimits,
        max_total=settings.ws_max_connections,
        max_per_client=settings.ws_max_per_client,
        send_timeout_s=settings.ws_send_timeout_s,
    )
    app.add_middleware(TokenGuard, token=settings.api_token, reads=not settings.loopback)
    app.add_middleware(
        HostOriginGuard,
        host=settings.host,
        allowed_hosts=settings.allowed_hosts,
        cors_origins=settings.cors_origins,
    )
    if settings.frontend and (settings.frontend / "index.html").is_file():
        app.mount("/", StaticFiles(directory=settings.frontend, html=True), name="frontend")
    return app

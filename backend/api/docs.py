"""The API documentation pages, /docs (Swagger UI) and /redoc (ReDoc),
served with their assets from the package (backend/api/docs_assets), so
they work on a machine without internet. A content security policy keeps
every request of these pages on this service: ReDoc's footer logo, the one
remote file either page would ask for, is not fetched."""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from pathlib import Path

from fastapi import FastAPI
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles

ASSETS = Path(__file__).with_name("docs_assets")
ASSETS_URL = "/docs-assets"
SWAGGER_UI_VERSION = "5.36.0"
REDOC_VERSION = "2.5.4"

# Scripts inline (the pages' own set-up) and from here; ReDoc searches in a
# worker started from a blob; images and fonts from here or inline.
CSP = (
    "default-src 'self'; script-src 'self' 'unsafe-inline' blob:; worker-src 'self' blob:; "
    "style-src 'self' 'unsafe-inline'; img-src 'self' data:; font-src 'self' data:; "
    "connect-src 'self'"
)


def install_docs(app: FastAPI) -> None:
    """Serve /docs and /redoc from the packaged assets (create the app with docs_url=None, redoc_url=None)."""
    app.mount(ASSETS_URL, StaticFiles(directory=ASSETS), name="docs-assets")
    spec = {"openapi_url": app.openapi_url or "/openapi.json", "title": f"{app.title} API"}
    favicon = f"{ASSETS_URL}/swagger-ui/favicon-32x32.png"
    pages: dict[str, Callable[[], HTMLResponse]] = {
        "/docs": partial(
            get_swagger_ui_html,
            **spec,
            swagger_js_url=f"{ASSETS_URL}/swagger-ui/swagger-ui-bundle.js",
            swagger_css_url=f"{ASSETS_URL}/swagger-ui/swagger-ui.css",
            swagger_favicon_url=favicon,
            # No validator badge: it would send the spec to an outside host.
            swagger_ui_parameters={"validatorUrl": None},
        ),
        "/redoc": partial(
            get_redoc_html,
            **spec,
            redoc_js_url=f"{ASSETS_URL}/redoc/redoc.standalone.js",
            redoc_favicon_url=favicon,
            with_google_fonts=False,
        ),
    }
    for path, render in pages.items():
        app.add_api_route(path, _local(render), methods=["GET"], include_in_schema=False)


def _local(render: Callable[[], HTMLResponse]) -> Callable[[], HTMLResponse]:
    """The route of a page from ``render``, under this service's content security policy."""

    def page() -> HTMLResponse:
        response = render()
        response.headers["Content-Security-Policy"] = CSP
        return response

    return page

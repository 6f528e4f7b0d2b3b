"""/docs and /redoc in chromium with every host but the service blocked:
both render the API from assets inside the package, and no request leaves
the machine."""

from __future__ import annotations

from urllib.parse import urlparse


def offline(page) -> tuple[list[str], list[str]]:
    """Block every host but 127.0.0.1; return (blocked, served) URLs as they happen."""
    blocked: list[str] = []
    served: list[str] = []

    def handle(route):
        url = route.request.url
        if urlparse(url).hostname == "127.0.0.1" or url.startswith(("data:", "blob:")):
            served.append(url)
            route.continue_()
        else:
            blocked.append(url)
            route.abort()

    page.route("**/*", handle)
    return blocked, served


def test_swagger_ui_renders_every_route_without_internet(page, service):
    blocked, served = offline(page)
    page.goto(f"{service.url}/docs")
    page.wait_for_selector(".opblock-summary-path")
    paths = {
        page.locator(".opblock-summary-path").nth(i).get_attribute("data-path")
        for i in range(page.locator(".opblock-summary-path").count())
    }
    spec = service.api("GET", "/openapi.json")
    assert paths == set(spec["paths"])
    assert blocked == []
    assert any("/docs-assets/swagger-ui/swagger-ui-bundle.js" in u for u in served)


def test_redoc_renders_without_internet(page, service):
    blocked, served = offline(page)
    # Its footer logo is remote: the page's content security policy stops it before any request.
    page.console_watch.allow("Content Security Policy")
    page.goto(f"{service.url}/redoc")
    page.wait_for_selector("h1:has-text('rtm')", timeout=30_000)
    page.get_by_text("/api/nets/{net_id}/jobs").first.wait_for()
    assert blocked == []
    assert any("/docs-assets/redoc/redoc.standalone.js" in u for u in served)
    assert all(urlparse(u).hostname in ("127.0.0.1", None) for u in served)

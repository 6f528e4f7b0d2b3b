"""The API documentation assets are package data: pip install ships them
(pyproject's package-data patterns match every file), and the service
serves them under /docs-assets with the pages /docs and /redoc pointing there."""

from __future__ import annotations

import tomllib
from pathlib import Path

import httpx
import pytest

from backend.api.docs import ASSETS

ROOT = Path(__file__).resolve().parents[2]


def test_every_asset_is_package_data():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    patterns = config["tool"]["setuptools"]["package-data"]["backend.api"]
    package = ROOT / "backend" / "api"
    shipped = {p for pattern in patterns for p in package.glob(pattern) if p.is_file()}
    files = {p for p in ASSETS.rglob("*") if p.is_file()}
    assert files and files <= shipped
    names = {p.relative_to(ASSETS).as_posix() for p in files}
    for need in (
        "swagger-ui/swagger-ui-bundle.js",
        "swagger-ui/swagger-ui.css",
        "swagger-ui/LICENSE",
        "redoc/redoc.standalone.js",
        "redoc/LICENSE",
    ):
        assert need in names


@pytest.mark.anyio
async def test_docs_pages_load_their_assets_from_the_service(client: httpx.AsyncClient):
    for page, asset in (("/docs", "swagger-ui-bundle.js"), ("/redoc", "redoc.standalone.js")):
        r = await client.get(page)
        assert r.status_code == 200
        assert "cdn" not in r.text and "googleapis" not in r.text
        assert "default-src 'self'" in r.headers["content-security-policy"]
        src = next(s for s in r.text.split('"') if s.endswith(asset))
        assert (await client.get(src)).status_code == 200

"""Request bodies: a chunked one over the limit is a 413 like a declared one
(it was FastAPI's 400 "error parsing the body"), JSON beyond the input bounds
is a 422 naming what, and bodies within the limit reach the route intact."""

from __future__ import annotations

import json
from collections.abc import AsyncIterator
from pathlib import Path

import httpx
import pytest

from backend.api.app import create_app
from backend.services import Services, Settings

pytestmark = pytest.mark.anyio

ROOT = Path(__file__).resolve().parents[2]
LIMIT = 64 * 1024


@pytest.fixture
async def small(tmp_path: Path) -> AsyncIterator[httpx.AsyncClient]:
    services = Services.open(
        Settings(data=tmp_path / "data", local_processes=None, max_body_bytes=LIMIT)
    )
    try:
        async with httpx.AsyncClient(
            transport=httpx.ASGITransport(app=create_app(services=services)),
            base_url="http://127.0.0.1",
        ) as c:
            yield c
    finally:
        services.close()


async def _chunks(total: int, size: int = 4096) -> AsyncIterator[bytes]:
    yield b'{"name": "'
    for _ in range(total // size):
        yield b"x" * size
    yield b'"}'


async def test_a_chunked_body_over_the_limit_is_a_413(small: httpx.AsyncClient) -> None:
    r = await small.post(
        "/api/nets", content=_chunks(2 * LIMIT), headers={"content-type": "application/json"}
    )
    assert "content-length" not in r.request.headers  # it really went chunked
    assert r.status_code == 413
    assert r.json()["error"] == {
        "code": "too_large",
        "message": f"request body over the limit of {LIMIT} bytes",
        "element": "body",
    }


async def test_a_chunked_body_within_the_limit_reaches_the_route(small: httpx.AsyncClient) -> None:
    doc = (ROOT / "nets/examples/exec/stepped.json").read_bytes()

    async def pieces() -> AsyncIterator[bytes]:
        for i in range(0, len(doc), 100):
            yield doc[i : i + 100]

    r = await small.post(
        "/api/nets", content=pieces(), headers={"content-type": "application/json"}
    )
    assert r.status_code == 201, r.text
    assert r.json()["document"]["name"] == json.loads(doc)["name"]


@pytest.mark.parametrize(
    ("body", "problem"),
    [
        ('{"net_id": ' + "[" * 100 + "]" * 100 + "}", "nested more than 64 levels deep"),
        ('{"net_id": "mutex", "seed": ' + "7" * 5000 + "}", "an integer of 5000 digits"),
        ('{"net_id": "\\ud800"}', "lone surrogate U+D800"),
    ],
)
async def test_json_beyond_the_bounds_is_a_422_naming_it(
    small: httpx.AsyncClient, body: str, problem: str
) -> None:
    r = await small.post("/api/runs", content=body, headers={"content-type": "application/json"})
    assert r.status_code == 422
    error = r.json()["error"]
    assert error["code"] == "invalid_request" and problem in error["problem"]
    assert error["element"].startswith("body")

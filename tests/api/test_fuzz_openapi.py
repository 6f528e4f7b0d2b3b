"""Fuzzing every endpoint of the OpenAPI schema with hypothesis: requests
built from the schema itself (path and query parameters, JSON bodies that
follow the body schema or are arbitrary JSON) never get a 5xx, and every
error has the single JSON error shape. Plus malformed and oversized bodies
and PNML import errors on the run endpoints' neighbours."""

from __future__ import annotations

import asyncio
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from urllib.parse import quote

import httpx
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from backend.api.app import create_app
from backend.services import Services, Settings
from backend.services.runs import RunOptions
from tests.conftest import example_doc

SLOW_OPS = {"/api/nets/{net_id}/analysis/{kind}", "/api/nets/{net_id}/analysis/coverability"}
SLOW_OPS |= {"/api/nets/{net_id}/jobs"}

JSON = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**70), 2**70)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=12),
    lambda kids: (
        st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=8), kids, max_size=4)
    ),
    max_leaves=12,
)


class Env:
    """One app, one event loop, and a pool of ids worth hitting."""

    def __init__(self, tmp: Path) -> None:
        self.services = Services.open(
            Settings(data=tmp / "data", local_processes=None, max_body_bytes=64 * 1024)
        )
        self.app = create_app(services=self.services)
        self.runner = asyncio.Runner()
        self.client = httpx.AsyncClient(
            transport=httpx.ASGITransport(app=self.app), base_url="http://127.0.0.1"
        )
        stepped = example_doc("exec/stepped.json")
        net = self.services.nets.create(stepped).id
        self.run = self.services.runs.create(net, RunOptions(backend="simulated")).id
        self.net = net
        self.schema = self.app.openapi()

    def request(self, method: str, url: str, **kw: Any) -> httpx.Response:
        return self.runner.run(self.client.request(method, url, **kw))

    def close(self) -> None:
        self.runner.run(self.services.runs.shutdown())
        self.runner.run(self.client.aclose())
        self.runner.close()
        self.services.close()


@pytest.fixture(scope="module")
def env(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Env]:
    e = Env(tmp_path_factory.mktemp("fuzz"))
    try:
        yield e
    finally:
        e.close()


def _resolve(schema: dict[str, Any], root: dict[str, Any]) -> dict[str, Any]:
    while "$ref" in schema:
        node: Any = root
        for part in schema["$ref"].lstrip("#/").split("/"):
            node = node[part]
        schema = node
    return schema


def from_schema(
    schema: dict[str, Any], root: dict[str, Any], depth: int = 0
) -> st.SearchStrategy[Any]:
    """Values shaped by a JSON schema (loosely: bounds are sometimes broken)."""
    schema = _resolve(schema, root)
    if depth > 4:
        return JSON
    for key in ("anyOf", "oneOf"):
        if key in schema:
            return st.one_of([from_schema(s, root, depth + 1) for s in schema[key]])
    if "allOf" in schema:
        return from_schema(schema["allOf"][0], root, depth + 1)
    if "const" in schema:
        return st.just(schema["const"])
    if "enum" in schema:
        return st.sampled_from(schema["enum"])
    kind = schema.get("type")
    if kind == "object":
        props = schema.get("properties", {})
        required = set(schema.get("required", []))
        return st.fixed_dictionaries(
            {k: from_schema(v, root, depth + 1) for k, v in props.items() if k in required},
            optional={
                k: from_schema(v, root, depth + 1) for k, v in props.items() if k not in required
            },
        )
    if kind == "array":
        return st.lists(from_schema(schema.get("items", {}), root, depth + 1), max_size=3)
    if kind == "string":
        return st.text(max_size=16) | st.sampled_from(["mutex", "step", "t0", "p0", "m1"])
    if kind == "integer":
        lo, hi = schema.get("minimum"), schema.get("maximum")
        inside = st.integers(lo if lo is not None else -(2**40), hi if hi is not None else 2**40)
        return inside | st.integers(-(2**64), 2**64)
    if kind == "number":
        return st.floats(allow_nan=False, allow_infinity=False, width=32) | st.integers(-5, 5)
    if kind == "boolean":
        return st.booleans()
    if kind == "null":
        return st.none()
    return JSON


def operations(schema: dict[str, Any]) -> list[tuple[str, str, dict[str, Any]]]:
    return [
        (path, method.upper(), op)
        for path, ops in sorted(schema["paths"].items())
        for method, op in sorted(ops.items())
    ]


OPS = operations(create_app(Settings(local_processes=None)).openapi())


def _check(r: httpx.Response, what: str) -> None:
    assert r.status_code < 500, f"{what} -> {r.status_code}: {r.text[:500]}"
    if r.status_code >= 400:
        body = r.json()
        assert set(body["error"]) >= {"code", "message"}, f"{what}: {body}"


@pytest.mark.parametrize(("path", "method", "op"), OPS, ids=[f"{m} {p}" for p, m, _ in OPS])
def test_no_endpoint_answers_5xx(env: Env, path: str, method: str, op: dict[str, Any]) -> None:
    root = env.schema
    ids = st.sampled_from([env.net, env.run, "mutex", "nope", "qualitative", "coverability"])
    params = op.get("parameters", [])
    path_params = {
        p["name"]: ids | st.text(min_size=1, max_size=10) for p in params if p["in"] == "path"
    }
    query = {
        p["name"]: from_schema(p.get("schema", {}), root) for p in params if p["in"] == "query"
    }
    content = op.get("requestBody", {}).get("content", {})
    body_schema = content.get("application/json", {}).get("schema")
    body = st.none() if body_schema is None else (from_schema(body_schema, root) | JSON)

    @settings(
        max_examples=6 if path in SLOW_OPS else 40,
        deadline=None,
        derandomize=True,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )
    @given(st.fixed_dictionaries(path_params), st.fixed_dictionaries({}, optional=query), body)
    def probe(pp: dict[str, str], qq: dict[str, Any], bb: Any) -> None:
        url = path
        for k, v in pp.items():
            url = url.replace("{" + k + "}", quote(v, safe=""))
        q = {k: json.dumps(v) if isinstance(v, dict | list) else str(v) for k, v in qq.items()}
        kw: dict[str, Any] = {"params": q}
        if bb is not None:
            kw["json"] = bb
        _check(env.request(method, url, **kw), f"{method} {url} {q} {bb!r}"[:300])

    probe()


@pytest.mark.parametrize(
    "path",
    [
        "/api/runs",
        "/api/runs/{run}/tokens",
        "/api/runs/{run}/breakpoints",
        "/api/runs/{run}/pause",
        "/api/nets",
    ],
)
def test_malformed_and_oversized_bodies(env: Env, path: str) -> None:
    url = path.replace("{run}", env.run)
    for content, ctype in (
        (b"{not json", "application/json"),
        (b"[1, 2", "application/json"),
        (b"\xff\xfe", "application/json"),
        (b"<xml/>", "application/xml"),
        (b"", "application/json"),
    ):
        r = env.request("POST", url, content=content, headers={"content-type": ctype})
        _check(r, f"{url} {content!r}")
        assert r.status_code in (409, 415, 422), (url, content, r.status_code)
    big = b'{"net_id": "' + b"x" * (65 * 1024) + b'"}'
    r = env.request("POST", url, content=big, headers={"content-type": "application/json"})
    assert r.status_code == 413 and r.json()["error"]["code"] == "too_large"


def test_pnml_import_errors_name_the_element(env: Env) -> None:
    pnml = (
        b'<?xml version="1.0"?><pnml><net id="n" type="http://www.pnml.org/version-2009/grammar/ptnet">'
        b'<page id="pg"><place id="p1"/><transition id="t1"/>'
        b'<arc id="a1" source="p1" target="t9"/></page></net></pnml>'
    )
    r = env.request(
        "POST", "/api/nets/import", content=pnml, headers={"content-type": "application/xml"}
    )
    assert r.status_code == 422
    assert "t9" in r.json()["error"]["element"] + r.json()["error"]["message"]
    r = env.request(
        "POST",
        "/api/nets/import",
        content=b"<pnml><net",
        headers={"content-type": "application/xml"},
    )
    assert r.status_code == 422 and r.json()["error"]["element"]

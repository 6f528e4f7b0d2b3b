"""Cross-site and DNS-rebinding access to the loopback service: a foreign
Origin cannot start, stop or delete, a foreign Host cannot read or delete,
a foreign Origin gets no websocket; same-origin browsers, cors_origins and
scripts without an Origin still can (docs/security.md)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import httpx
import pytest

from backend.api.app import create_app
from backend.api.security import OriginPolicy, split_host
from backend.services import Services, Settings
from backend.services.runs import RunOptions
from tests.conftest import example_doc

pytestmark = pytest.mark.anyio

EVIL = "http://evil.example"


def _stepped() -> dict[str, Any]:
    return example_doc("exec/stepped.json")


async def _new_run(client: httpx.AsyncClient) -> str:
    net = (await client.post("/api/nets", json=_stepped())).json()
    run = await client.post("/api/runs", json={"net_id": net["id"], "backend": "simulated"})
    assert run.status_code == 201, run.text
    return run.json()["id"]


@pytest.mark.parametrize("action", ["start", "pause", "resume", "stop", "step"])
async def test_a_foreign_origin_cannot_drive_a_run(client: httpx.AsyncClient, action: str) -> None:
    run_id = await _new_run(client)
    r = await client.post(f"/api/runs/{run_id}/{action}", headers={"Origin": EVIL})
    assert r.status_code == 403
    err = r.json()["error"]
    assert err["code"] == "forbidden_origin" and err["element"] == "Origin"
    assert EVIL in err["message"]
    assert (await client.get(f"/api/runs/{run_id}")).json()["state"] == "created"


async def test_a_foreign_referer_counts_when_there_is_no_origin(client: httpx.AsyncClient) -> None:
    run_id = await _new_run(client)
    r = await client.post(f"/api/runs/{run_id}/start", headers={"Referer": EVIL + "/page.html"})
    assert r.status_code == 403 and r.json()["error"]["element"] == "Referer"
    r = await client.post(f"/api/runs/{run_id}/start", headers={"Origin": "null"})
    assert r.status_code == 403, "a sandboxed frame's opaque origin is foreign"


async def test_a_rebinding_host_can_neither_delete_nor_read(client: httpx.AsyncClient) -> None:
    net = (await client.post("/api/nets", json=_stepped())).json()
    for method in ("DELETE", "GET"):
        r = await client.request(method, f"/api/nets/{net['id']}", headers={"Host": "evil.example"})
        assert r.status_code == 421, (method, r.text)
        err = r.json()["error"]
        assert err["code"] == "misdirected_host" and err["element"] == "Host"
        assert "evil.example" in err["message"]
    r = await client.get("/openapi.json", headers={"Host": "evil.example:8000"})
    assert r.status_code == 421
    assert (await client.get(f"/api/nets/{net['id']}")).status_code == 200


@pytest.mark.parametrize(
    "host",
    ["127.0.0.1:8000", "localhost:8000", "LOCALHOST", "[::1]:8000", "127.1.2.3", "a.localhost"],
)
async def test_loopback_names_and_same_origin_browsers_pass(
    client: httpx.AsyncClient, host: str
) -> None:
    run_id = await _new_run(client)
    r = await client.post(
        f"/api/runs/{run_id}/start", headers={"Host": host, "Origin": f"http://{host}"}
    )
    assert r.status_code == 200, r.text


async def test_scripts_without_an_origin_keep_working(client: httpx.AsyncClient) -> None:
    run_id = await _new_run(client)  # httpx sends no Origin
    assert (await client.post(f"/api/runs/{run_id}/start")).status_code == 200


async def test_cors_origins_and_allowed_hosts_are_honoured(tmp_path: Path) -> None:
    settings = Settings(
        data=tmp_path / "data",
        local_processes=None,
        cors_origins=("http://editor.example:5173",),
        allowed_hosts=("rtm.lab.example",),
    )
    services = Services.open(settings)
    try:
        app = create_app(services=services)
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://rtm.lab.example") as c:
            run_id = await _new_run(c)
            ok = await c.post(
                f"/api/runs/{run_id}/start", headers={"Origin": "http://editor.example:5173"}
            )
            assert ok.status_code == 200, ok.text
            other_port = await c.post(
                f"/api/runs/{run_id}/stop", headers={"Origin": "http://editor.example:9999"}
            )
            assert other_port.status_code == 403
            assert (await c.get("/api/nets", headers={"Host": "other.example"})).status_code == 421
    finally:
        services.close()


async def test_a_foreign_origin_gets_no_websocket(services: Services) -> None:
    from tests.api.test_ws_hub import _ws_call

    app = create_app(services=services)
    net = services.nets.create(_stepped()).id
    run_id = services.runs.create(net, RunOptions(backend="simulated")).id
    path = f"/ws/runs/{run_id}"
    refused = await _ws_call(
        app, path, headers=[(b"host", b"127.0.0.1"), (b"origin", EVIL.encode())]
    )
    assert refused == [{"type": "websocket.close", "code": 4403}]
    rebinding = await _ws_call(app, path, headers=[(b"host", b"evil.example")])
    assert rebinding == [{"type": "websocket.close", "code": 4421}]
    same = await _ws_call(
        app, path, headers=[(b"host", b"127.0.0.1:8000"), (b"origin", b"http://127.0.0.1:8000")]
    )
    assert same[0]["type"] == "websocket.accept"
    assert json.loads(same[1]["text"])["type"] == "snapshot"


async def test_the_refusal_of_a_websocket_is_a_json_403_where_the_server_can_send_one(
    services: Services,
) -> None:
    """uvicorn offers the websocket denial-response extension: the browser's
    handshake then gets the same JSON error shape as HTTP."""
    from tests.api.test_ws_hub import _ws_call

    app = create_app(services=services)
    sent = await _ws_call(
        app,
        "/ws/runs/x",
        headers=[(b"host", b"127.0.0.1"), (b"origin", EVIL.encode())],
        extensions={"websocket.http.response": {}},
    )
    assert sent[0]["type"] == "websocket.http.response.start" and sent[0]["status"] == 403
    body = b"".join(m.get("body", b"") for m in sent[1:])
    assert json.loads(body)["error"]["code"] == "forbidden_origin"


def test_origin_comparison_normalises_default_ports_and_case() -> None:
    policy = OriginPolicy()
    assert policy.allows("http://LocalHost", "localhost:80")
    assert policy.allows("https://rtm.example", "rtm.example:443")
    assert not policy.allows("http://localhost:8001", "localhost:8000")
    assert not policy.allows("http://localhost.evil.example", "localhost")
    assert not policy.allows("garbage", "localhost")
    assert split_host("[::1]") == ("::1", None)

"""API and task-server tokens: strong ones only, required for reads too off
loopback, compared as bytes (a header that is not UTF-8 is a 401, not a
500), generated and printed once by ``rtm serve`` off loopback, never in
the settings it prints (docs/security.md)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import httpx
import pytest

from backend import launch
from backend.petri.errors import NetError
from backend.services import load_settings
from tests.api.test_ws_hub import _ws_call
from tests.conftest import app_client, rtm_cli

pytestmark = pytest.mark.anyio

TOKEN = "k" * 20 + "-0123456789ab"  # 33 characters


async def test_off_loopback_every_read_needs_the_token(tmp_path: Path) -> None:
    # host is only the Settings value under test: app_client drives the app
    # in this process through httpx.ASGITransport, and no socket is bound
    async with app_client(tmp_path / "data", host="0.0.0.0", api_token=TOKEN) as (c, app):
        for path in ("/api/nets", "/api/health", "/openapi.json", "/"):
            r = await c.get(path)
            assert r.status_code == 401, path
            assert r.json()["error"]["code"] == "unauthorized"
        ok = await c.get("/api/nets", headers={"Authorization": f"Bearer {TOKEN}"})
        assert ok.status_code == 200
        # a browser comes once with ?token= and then carries the cookie
        first = await c.get(f"/?token={TOKEN}")
        assert first.status_code == 200
        cookie = first.headers["set-cookie"]
        assert "HttpOnly" in cookie and "SameSite=Strict" in cookie
        assert (await c.get("/api/nets")).status_code == 200  # the cookie jar sends it
        assert await _ws_call(app, "/ws/runs/x") == [{"type": "websocket.close", "code": 4401}]


async def test_on_loopback_reads_stay_open_and_changes_need_the_token(tmp_path: Path) -> None:
    async with app_client(tmp_path / "data", api_token=TOKEN) as (c, _):
        assert (await c.get("/api/nets")).status_code == 200
        assert (await c.delete("/api/nets/mutex")).status_code == 401


async def test_an_authorization_header_that_is_not_utf8_is_a_401(tmp_path: Path) -> None:
    async with app_client(tmp_path / "data", api_token=TOKEN) as (c, _):
        for value in (b"Bearer \xff\xfe\xfd", b"\xc3\x28", b"Bearer " + TOKEN.encode()[:-1]):
            r = await c.post("/api/nets", json={}, headers={b"authorization": value})
            assert r.status_code == 401, (value, r.text)
            assert r.json()["error"]["element"] == "token"


@pytest.mark.parametrize("token", ["x", "s" * 31, "change-me-arm-token-but-long-enough-now"])
def test_a_weak_api_token_is_refused_at_start(tmp_path: Path, token: str) -> None:
    with pytest.raises(NetError) as err:
        load_settings(data=tmp_path, api_token=token, env={})
    assert err.value.element == "api_token"
    assert token not in str(err.value), "a refused token is not echoed either"


def _rtm(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return rtm_cli(*args, env=env, timeout=60)


def test_serve_exits_2_naming_a_short_api_token(tmp_path: Path) -> None:
    r = _rtm("serve", "--data", str(tmp_path / "data"), "--api-token", "abc", "--no-robot")
    assert r.returncode == 2, r.stderr
    assert "api_token" in r.stderr and "at least 32" in r.stderr
    assert "Traceback" not in r.stderr and "abc" not in r.stdout
    assert not (tmp_path / "data").exists()


def test_serve_off_loopback_generates_a_token_and_prints_it_once(tmp_path: Path) -> None:
    argv = launch.rtm(
        *("serve", "--host", "0.0.0.0", "--port", "0", "--data", str(tmp_path / "data")),
        *("--no-robot", "--no-task-servers"),
    )
    with launch.Launched(argv, name="rtm serve off loopback") as proc:
        opened = proc.wait_line("?token=", 60)
        lines = proc.lines[: proc.lines.index(opened) + 1]
        settings_line = next(line for line in lines if line.startswith("rtm serve settings"))
        assert '"api_token": "(set)"' in settings_line
        url = next(line.split("open ", 1)[1].strip() for line in lines if "?token=" in line)
        token = url.split("?token=", 1)[1]
        assert len(token) >= 32
        assert "".join(lines).count(token) == 2  # the token and the URL, in one message
        port = url.split(":")[2].split("/")[0]
        base = f"http://127.0.0.1:{port}"
        assert httpx.get(f"{base}/api/nets", timeout=10).status_code == 401
        auth = {"Authorization": f"Bearer {token}"}
        assert httpx.get(f"{base}/api/nets", headers=auth, timeout=10).status_code == 200
        # Through uvicorn: a websocket from a foreign page is an HTTP 403 with the
        # JSON error shape (the denial-response extension), before the token.
        from websockets.exceptions import InvalidStatus
        from websockets.sync.client import connect

        with pytest.raises(InvalidStatus) as refused:
            connect(
                f"ws://127.0.0.1:{port}/ws/servers?token={token}",
                origin="http://evil.example",  # type: ignore[arg-type]
                proxy=None,
                open_timeout=10,
            )
        assert refused.value.response.status_code == 403
        assert json.loads(refused.value.response.body)["error"]["code"] == "forbidden_origin"
        with connect(f"ws://127.0.0.1:{port}/ws/servers?token={token}", proxy=None) as ws:
            assert json.loads(ws.recv(timeout=10))["type"] == "servers"


TASKS = """\
[server]
name = "arm"
token = "{token}"

[[action]]
name = "noop"
argv = ["{{python}}", "-c", "pass"]
"""


@pytest.mark.parametrize(
    ("token", "why"),
    [("change-me-arm-token", "example placeholder"), ("only-sixteen-chr", "at least 32")],
)
def test_the_task_server_refuses_a_weak_token_off_loopback(
    tmp_path: Path, token: str, why: str
) -> None:
    tasks = tmp_path / "tasks.toml"
    tasks.write_text(TASKS.format(token=token), encoding="utf-8")
    r = _rtm("task-server", "--config", str(tasks), "--host", "0.0.0.0", "--port", "0")
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert why in r.stderr and "--host 0.0.0.0" in r.stderr and "Traceback" not in r.stderr
    assert "listening" not in r.stdout and token not in r.stderr
    env_only = tmp_path / "env.toml"
    env_only.write_text(TASKS.format(token=token).replace(f'token = "{token}"\n', ""), "utf-8")
    r = _rtm(
        "task-server",
        *("--config", str(env_only), "--host", "0.0.0.0", "--port", "0"),
        env={"RTM_TASK_SERVER_TOKEN": token},
    )
    assert r.returncode == 2 and "RTM_TASK_SERVER_TOKEN" in r.stderr

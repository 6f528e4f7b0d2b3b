"""The run websocket against a real ``rtm serve`` process (uvicorn) that
starts the exec example task servers itself: snapshot, every record in order
exactly once, reconnect with the last sequence number, late joiners,
heartbeats, and every message valid against backend.api.messages."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from websockets.asyncio.client import connect

from backend import launch
from backend.api.messages import parse_ws_message
from tests.conftest import EXEC_LOCAL, local_serve, looping_pick_place

pytestmark = pytest.mark.anyio

ROOT = Path(__file__).resolve().parents[2]
EXEC = ROOT / "nets" / "examples" / "exec"


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[launch.Service]:
    """``rtm serve`` whose local file starts the arm and vision task servers;
    heartbeats every 0.3 s."""
    env = {**os.environ, "RTM_WS_HEARTBEAT_S": "0.3"}
    with local_serve(tmp_path_factory.mktemp("ws"), EXEC_LOCAL, env=env) as srv:
        yield srv


def new_run(srv: launch.Service, cycles: int) -> str:
    with httpx.Client(base_url=srv.url, timeout=30) as c:
        net = c.post("/api/nets", json=looping_pick_place(cycles)).json()
        r = c.post("/api/runs", json={"net_id": net["id"], "max_firings": 3 * cycles})
    assert r.status_code == 201, r.text
    return r.json()["id"]


async def read_until_finished(ws: Any, into: list[dict[str, Any]], kinds: list[str]) -> None:
    async for frame in ws:
        msg = parse_ws_message(frame)  # every frame is one of the declared messages
        kinds.append(msg.type)  # type: ignore[attr-defined]
        data = json.loads(frame)
        if data["type"] == "record":
            into.append(data["record"])
            if data["record"]["type"] == "run_finished":
                return


async def test_snapshot_then_every_record_once_in_order(server: launch.Service) -> None:
    run_id = new_run(server, cycles=3)
    ws_url = server.url.replace("http", "ws") + f"/ws/runs/{run_id}"
    async with connect(ws_url) as a, connect(ws_url + "?after=0") as b:
        snap = json.loads(await asyncio.wait_for(a.recv(), 30))
        assert snap["type"] == "snapshot" and snap["state"] == "created"
        assert snap["marking"] == {"ready": 1} and snap["enabled"] == ["t_start"]
        assert snap["last_seq"] == 0 and snap["running"] == []
        assert json.loads(await asyncio.wait_for(b.recv(), 30))["type"] == "snapshot"
        async with httpx.AsyncClient(base_url=server.url, timeout=30) as c:
            r = await c.post(f"/api/runs/{run_id}/start")
            assert r.status_code == 200, r.text
        got_a: list[dict[str, Any]] = []
        got_b: list[dict[str, Any]] = []
        kinds_a: list[str] = []
        await asyncio.wait_for(
            asyncio.gather(
                read_until_finished(a, got_a, kinds_a), read_until_finished(b, got_b, [])
            ),
            60,
        )
    stored = httpx.get(f"{server.url}/api/runs/{run_id}/records").json()
    assert got_a == got_b == stored
    assert [r["seq"] for r in stored] == list(range(1, len(stored) + 1))
    assert stored[-1]["reason"] == "limit"
    dispatched = {r["server"] for r in stored if r["type"] == "dispatched"}
    assert dispatched == {"arm", "vision"}  # the real task servers ran the actions
    assert "state" in kinds_a


async def test_reconnect_with_the_last_seq_gets_exactly_what_was_missed(
    server: launch.Service,
) -> None:
    run_id = new_run(server, cycles=3)
    ws_url = server.url.replace("http", "ws") + f"/ws/runs/{run_id}"
    first: list[dict[str, Any]] = []
    async with connect(ws_url + "?after=0") as ws:
        await asyncio.wait_for(ws.recv(), 30)  # snapshot
        async with httpx.AsyncClient(base_url=server.url, timeout=30) as c:
            await c.post(f"/api/runs/{run_id}/start")
        while len(first) < 5:
            data = json.loads(await asyncio.wait_for(ws.recv(), 30))
            if data["type"] == "record":
                first.append(data["record"])
    # gone for a while: the run goes on without us, until it wrote records we missed
    async with httpx.AsyncClient(base_url=server.url, timeout=30) as c:
        deadline = time.monotonic() + 30
        while (await c.get(f"/api/runs/{run_id}")).json()["last_seq"] <= first[-1]["seq"] + 2:
            assert time.monotonic() < deadline, "the run wrote nothing while the client was away"
            await asyncio.sleep(0.05)
    rest: list[dict[str, Any]] = []
    async with connect(ws_url + f"?after={first[-1]['seq']}") as ws:
        snap = json.loads(await asyncio.wait_for(ws.recv(), 30))
        assert snap["type"] == "snapshot" and snap["last_seq"] >= first[-1]["seq"]
        await asyncio.wait_for(read_until_finished(ws, rest, []), 60)
    stored = httpx.get(f"{server.url}/api/runs/{run_id}/records").json()
    assert first + rest == stored  # no gap, no duplicate

    # a late joiner after the end gets the whole stream from the store
    late: list[dict[str, Any]] = []
    async with connect(ws_url + "?after=0") as ws:
        snap = json.loads(await asyncio.wait_for(ws.recv(), 30))
        assert snap["state"] == "finished" and snap["last_seq"] == stored[-1]["seq"]
        await asyncio.wait_for(read_until_finished(ws, late, []), 30)
        # then only heartbeats (the server's interval is 0.3 s here)
        beat = json.loads(await asyncio.wait_for(ws.recv(), 5))
        assert beat["type"] == "heartbeat"
    assert late == stored


async def test_unknown_run_and_bad_after_are_refused(server: launch.Service) -> None:
    base = server.url.replace("http", "ws")
    async with connect(base + "/ws/runs/nope") as ws:
        msg = json.loads(await asyncio.wait_for(ws.recv(), 30))
        assert msg["type"] == "error" and msg["code"] == "not_found"
    async with connect(base + "/ws/runs/nope?after=x") as ws:
        msg = json.loads(await asyncio.wait_for(ws.recv(), 30))
        assert msg["type"] == "error" and "after" in msg["message"]


def test_servers_are_started_and_healthy(server: launch.Service) -> None:
    deadline = time.monotonic() + 20
    while True:
        rows = httpx.get(server.url + "/api/servers").json()
        if all(r["connected"] for r in rows) or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    assert {r["name"] for r in rows} == {"arm", "vision"}
    for r in rows:
        assert r["connected"] and r["last_heartbeat"] > time.time() - 5
        assert r["process"]["state"] == "running" and r["url"].startswith("ws://127.0.0.1:")


async def test_server_health_is_live_over_its_websocket_and_a_killed_server_shows(
    server: launch.Service,
) -> None:
    """/ws/servers: every task server with its protocol version, its running
    actions (each one a dispatch of a live run, on that server), and, once
    its process is killed, disconnected with the last error and the exit."""
    ws_url = server.url.replace("http", "ws") + "/ws/servers"
    run_id = new_run(server, 20)
    seen_running: list[dict[str, Any]] = []
    async with connect(ws_url) as ws:
        first = json.loads(await asyncio.wait_for(ws.recv(), 30))
        assert first["type"] == "servers"
        by_name = {s["name"]: s for s in first["servers"]}
        assert set(by_name) == {"arm", "vision"}
        for s in by_name.values():
            assert s["protocol_version"] == 1 and s["process"]["restarts"] == 0
        assert {p["name"] for p in first["processes"]} == {"arm", "vision"}
        with httpx.Client(base_url=server.url, timeout=30) as c:
            c.post(f"/api/runs/{run_id}/start")
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline:
                msg = json.loads(await asyncio.wait_for(ws.recv(), 10))
                for s in msg["servers"]:
                    seen_running += [{**r, "server": s["name"]} for r in s["running"]]
                if c.get(f"/api/runs/{run_id}").json()["state"] != "running":
                    break
            records = c.get(f"/api/runs/{run_id}/records", params={"limit": 10000}).json()
            dispatched = {r["request_id"]: r for r in records if r["type"] == "dispatched"}
            assert seen_running, "no action was ever shown running in 20 cycles"
            for r in seen_running:
                assert r["run_id"] == run_id
                assert dispatched[r["request_id"]]["server"] == r["server"]
                assert dispatched[r["request_id"]]["action"] == r["action"]
            procs = c.get("/api/processes").json()
            vision = next(p for p in procs if p["name"] == "vision")
            os.killpg(vision["pid"], signal.SIGKILL)
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline:
                msg = json.loads(await asyncio.wait_for(ws.recv(), 10))
                gone = next(s for s in msg["servers"] if s["name"] == "vision")
                if not gone["connected"] and gone["process"]["state"] != "running":
                    break
            else:
                pytest.fail(f"the killed vision server still shows: {gone}")
            assert gone["last_error"] and gone["last_error_at"] > 0
            assert gone["process"]["exit_code"] is not None
            arm = next(s for s in msg["servers"] if s["name"] == "arm")
            assert arm["connected"] and arm["last_error"] is None

"""Limits on work: analysis jobs queue behind a pool of workers and each is
held to a memory limit (the job fails saying so, the service goes on);
websockets are capped per client and in all; a client that does not take
its messages is dropped with a close code, and its records wait in the
store for its reconnect (docs/security.md, "Work limits")."""

from __future__ import annotations

import asyncio
import json
import time
from pathlib import Path
from typing import Any

import httpx
import pytest

from backend.api.app import create_app
from backend.services import Services, Settings
from backend.services.jobs import JobManager, JobState
from backend.services.runs import RunOptions
from tests.conftest import example_doc

STEPPED = example_doc("exec/stepped.json")


def _cycles(n: int) -> dict[str, Any]:
    """n independent two-state cycles: 2**n markings, so an exploration
    with a large max_states grows until something stops it."""
    places = [{"id": f"a{i}", "initial_tokens": 1} for i in range(n)]
    places += [{"id": f"b{i}"} for i in range(n)]
    transitions = [{"id": f"{k}{i}"} for k in "fg" for i in range(n)]
    arcs = []
    for i in range(n):
        arcs += [
            {"source": f"a{i}", "target": f"f{i}"},
            {"source": f"f{i}", "target": f"b{i}"},
            {"source": f"b{i}", "target": f"g{i}"},
            {"source": f"g{i}", "target": f"a{i}"},
        ]
    return {"name": "cycles", "net": {"places": places, "transitions": transitions, "arcs": arcs}}


def _document(data: dict[str, Any]) -> dict[str, Any]:
    from backend.petri.io import load_net_text

    return load_net_text(json.dumps(data)).model_dump(mode="json")


def _until(condition: Any, bound_s: float = 60.0) -> None:
    """Poll ``condition`` until it holds, for at most ``bound_s``."""
    end = time.monotonic() + bound_s
    while not condition():
        assert time.monotonic() < end, "condition not reached"
        time.sleep(0.05)


def test_jobs_queue_behind_the_pool_in_submission_order() -> None:
    pool = JobManager(max_workers=2, memory_limit_bytes=None)
    big = _document(_cycles(30))
    jobs = [pool.submit("qualitative", f"n{i}", big, {"max_states": 10**8}) for i in range(4)]
    try:
        # Nothing finishes this fast (each job is a new Python process).
        assert [j.state for j in jobs] == ["running", "running", "queued", "queued"]
        assert jobs[2]._process is None and jobs[3]._process is None
        pool.cancel(jobs[3].id)  # a queued job is cancelled without ever starting
        assert jobs[3].state is JobState.CANCELLED and jobs[3].finished.is_set()
        pool.cancel(jobs[0].id)  # frees a worker: the oldest waiting job takes it
        _until(lambda: jobs[2].state is JobState.RUNNING)
        assert jobs[1].state is JobState.RUNNING and jobs[3]._process is None
        assert sum(j.state is JobState.RUNNING for j in jobs) == 2
    finally:
        pool.shutdown()
        for j in jobs:
            pool.wait(j, 30)


def test_the_default_pool_is_one_worker_per_core_and_a_quarter_of_the_ram() -> None:
    import os

    from backend.services.jobs import machine_memory_bytes

    pool = JobManager()
    assert pool.max_workers == os.cpu_count()
    total = machine_memory_bytes()
    assert total is not None and pool.memory_limit == total // 4


@pytest.mark.anyio
async def test_a_job_over_its_memory_limit_fails_saying_so_and_the_service_goes_on(
    tmp_path: Path,
) -> None:
    """640 MiB of address space: enough for an analysis process (Python,
    numpy, scipy and OpenBLAS's buffers map about 300 MiB) and a small net
    (the first job), not for 2**30 markings (the second)."""
    settings = Settings(
        data=tmp_path / "data", local_processes=None, analysis_memory_mb=640, analysis_workers=2
    )
    services = Services.open(settings)
    try:
        async with httpx.AsyncClient(
            transport=httpx.ASGITransport(app=create_app(services=services)),
            base_url="http://127.0.0.1",
        ) as c:
            small = (await c.post("/api/nets", json=STEPPED)).json()["id"]
            big = (await c.post("/api/nets", json=_cycles(30))).json()["id"]
            body = {"kind": "qualitative", "params": {"max_states": 10**8}}
            fine = (await c.post(f"/api/nets/{small}/jobs", json=body)).json()["job_id"]
            huge = (await c.post(f"/api/nets/{big}/jobs", json=body)).json()["job_id"]
            views = {}
            for job_id in (fine, huge):
                for _ in range(1200):  # at most 120 s
                    views[job_id] = (await c.get(f"/api/jobs/{job_id}")).json()
                    if views[job_id]["state"] in ("done", "failed"):
                        break
                    await asyncio.sleep(0.1)
            assert views[fine]["state"] == "done", views[fine]
            assert views[huge]["state"] == "failed"
            error = views[huge]["error"]
            assert error["code"] == "memory_limit", error
            assert "more than 640 MiB" in error["message"] and "max_states" in error["message"]
            assert (await c.get("/api/health")).status_code == 200
    finally:
        services.close()


# -- websockets ------------------------------------------------------------------------


def _ws_scope(path: str, client: str) -> dict[str, Any]:
    return {
        "type": "websocket",
        "asgi": {"version": "3.0"},
        "scheme": "ws",
        "path": path,
        "raw_path": path.encode(),
        "query_string": b"",
        "headers": [(b"host", b"127.0.0.1:8000")],
        "client": (client, 5000),
        "server": ("127.0.0.1", 8000),
        "subprotocols": [],
        "extensions": {},
        "state": {},
    }


class Peer:
    """One websocket client at the ASGI level; ``reads`` False: it takes no
    message, so every send of the app blocks (a full TCP window)."""

    def __init__(
        self,
        app: Any,
        path: str,
        client: str = "127.0.0.1",
        reads: bool = True,
        delay_s: float = 0.0,
    ):
        self.delay_s = delay_s  # how long the peer takes to read each message
        self.sent: list[dict[str, Any]] = []
        self.inbox: asyncio.Queue[dict[str, Any]] = asyncio.Queue()
        self.inbox.put_nowait({"type": "websocket.connect"})
        self.reads = reads
        self.accepted = asyncio.Event()
        self.closed = asyncio.Event()
        self.task = asyncio.create_task(app(_ws_scope(path, client), self.receive, self.send))

    async def receive(self) -> dict[str, Any]:
        return await self.inbox.get()

    async def send(self, message: dict[str, Any]) -> None:
        if message["type"] == "websocket.send" and not self.reads:
            await asyncio.Event().wait()  # never returns: the peer does not read
        if message["type"] == "websocket.send" and self.delay_s:
            await asyncio.sleep(self.delay_s)
        self.sent.append(message)
        if message["type"] == "websocket.accept":
            self.accepted.set()
        if message["type"] == "websocket.close":
            self.closed.set()

    async def leave(self) -> None:
        self.inbox.put_nowait({"type": "websocket.disconnect", "code": 1000})
        await asyncio.wait_for(self.task, 10)

    @property
    def close_code(self) -> int | None:
        codes = [m.get("code") for m in self.sent if m["type"] == "websocket.close"]
        return codes[0] if codes else None


@pytest.fixture
def capped(tmp_path: Path) -> Any:
    settings = Settings(
        data=tmp_path / "data",
        local_processes=None,
        ws_max_connections=5,
        ws_max_per_client=3,
        ws_send_timeout_s=0.3,
    )
    services = Services.open(settings)
    try:
        yield services
    finally:
        services.close()


@pytest.mark.anyio
async def test_websockets_are_capped_per_client_and_in_all(capped: Services) -> None:
    app = create_app(services=capped)
    run_id = capped.runs.create("mutex", RunOptions(backend="simulated", accept_priority=True)).id
    path = f"/ws/runs/{run_id}"
    first = [Peer(app, path, "127.0.0.1") for _ in range(3)]
    for peer in first:
        await asyncio.wait_for(peer.accepted.wait(), 10)
    fourth = Peer(app, path, "127.0.0.1")
    await asyncio.wait_for(fourth.task, 10)
    assert fourth.close_code == 4429 and not fourth.accepted.is_set()
    others = [Peer(app, path, "127.0.0.2"), Peer(app, path, "127.0.0.3")]
    for peer in others:
        await asyncio.wait_for(peer.accepted.wait(), 10)
    over = Peer(app, path, "127.0.0.4")  # 5 open: the service's total
    await asyncio.wait_for(over.task, 10)
    assert over.close_code == 4429
    await first[0].leave()  # one leaves: a place is free again
    again = Peer(app, path, "127.0.0.1")
    await asyncio.wait_for(again.accepted.wait(), 10)
    for peer in [*first[1:], *others, again]:
        await peer.leave()


@pytest.mark.anyio
async def test_a_client_that_does_not_read_is_dropped_and_catches_up_on_reconnect(
    capped: Services,
) -> None:
    app = create_app(services=capped)
    run_id = capped.runs.create("mutex", RunOptions(backend="simulated", accept_priority=True)).id
    stuck = Peer(app, f"/ws/runs/{run_id}", reads=False)
    await asyncio.wait_for(stuck.task, 10)  # its snapshot never leaves: dropped
    assert stuck.close_code == 4408
    await capped.runs.start(run_id)
    for _ in range(200):
        if capped.store.records(run_id, after=0, limit=5):
            break
        await asyncio.sleep(0.05)
    from tests.api.test_ws_hub import _ws_call

    sent = await _ws_call(app, f"/ws/runs/{run_id}", "after=0")
    assert sent[0]["type"] == "websocket.accept"
    assert json.loads(sent[1]["text"])["type"] == "snapshot"
    stored = capped.store.records(run_id, after=0, limit=10_000)
    assert stored, "the run wrote records while the client was away"


@pytest.mark.anyio
async def test_a_slow_reader_within_the_send_timeout_stays_connected(tmp_path: Path) -> None:
    """Each message taken within the send timeout (0.15 s of 0.3 s), for
    longer in all than the timeout (heartbeats every 0.05 s keep it
    sending): the deadline is per message, not per connection, so the
    client is not dropped."""
    services = Services.open(
        Settings(
            data=tmp_path / "data",
            local_processes=None,
            ws_send_timeout_s=0.3,
            ws_heartbeat_s=0.05,
        )
    )
    try:
        app = create_app(services=services)
        run_id = services.runs.create(
            "mutex", RunOptions(backend="simulated", accept_priority=True)
        ).id
        slow = Peer(app, f"/ws/runs/{run_id}", delay_s=0.15)
        for _ in range(200):
            if sum(m["type"] == "websocket.send" for m in slow.sent) >= 5:  # >= 0.75 s
                break
            await asyncio.sleep(0.05)
        sends = sum(m["type"] == "websocket.send" for m in slow.sent)
        assert sends >= 5 and slow.close_code is None and not slow.task.done()
        await slow.leave()
    finally:
        services.close()

"""The hub in process: a client that does not read at all cannot hold the
run back, and still gets every record in order once it reads again (caught
up from the store); the API token guards websockets; the exported message
schema is current."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path
from typing import Any

import pytest

from backend.api.app import create_app
from backend.api.hub import Hub
from backend.api.messages import json_schema, parse_ws_message
from backend.services import Services, Settings
from backend.services.runs import RunOptions
from tests.conftest import net_doc, task

pytestmark = pytest.mark.anyio

ROOT = Path(__file__).resolve().parents[2]

LOOP = net_doc(
    "idle>t_go>work>t_done>idle",
    name="busy loop",
    marking={"idle": 1},
    tasks=[task("work", ("tick",))],
)


async def test_a_blocked_client_neither_slows_the_run_nor_loses_records(tmp_path: Path) -> None:
    services = Services.open(Settings(data=tmp_path / "data", local_processes=None))
    try:
        hub = Hub(services, max_queue=8, page=16)
        net_id = services.nets.create(LOOP).id
        run = services.runs.create(
            net_id, RunOptions(backend="simulated", time_scale=0.0, max_firings=200)
        )
        gate = asyncio.Event()
        slow: list[dict[str, Any]] = []
        fast: list[dict[str, Any]] = []
        batched: list[dict[str, Any]] = []
        sizes: list[int] = []

        def sender(into: list[dict[str, Any]], blocked: bool) -> Any:
            async def send(text: str) -> None:
                if blocked:
                    await gate.wait()
                msg = json.loads(text)
                parse_ws_message(text)
                batch = msg["records"] if msg["type"] == "records" else [msg.get("record")]
                if msg["type"] in ("record", "records"):
                    into.extend(batch)
                    if batch[-1]["type"] == "run_finished":
                        raise asyncio.CancelledError  # done: leave the stream

            return send

        sub_slow, snap = hub.subscribe(run.id, after=0)
        sub_fast, _ = hub.subscribe(run.id, after=0)
        sub_batch, _ = hub.subscribe(run.id, after=0, batch=7)

        async def batch_send(text: str) -> None:
            msg = json.loads(text)
            if msg["type"] == "records":
                sizes.append(len(msg["records"]))
            await sender(batched, False)(text)

        assert snap.type == "snapshot" and snap.state == "created"
        streams = [
            asyncio.create_task(hub.stream(sub_slow, sender(slow, True))),
            asyncio.create_task(hub.stream(sub_fast, sender(fast, False))),
            asyncio.create_task(hub.stream(sub_batch, batch_send)),
        ]
        await services.runs.start(run.id)

        async def finished() -> None:
            while services.runs.view(run.id).state != "finished":
                await asyncio.sleep(0.005)

        await asyncio.wait_for(finished(), 60)  # a run that never ends fails, not hangs
        # the run ended while the slow client had not taken a single record
        assert slow == []
        assert sub_slow.overflows > 0 and len(sub_slow.queue) <= 8
        gate.set()
        await asyncio.wait_for(asyncio.gather(*streams, return_exceptions=True), 20)
        stored = services.store.records(run.id, limit=100_000)
        assert len(stored) > 400
        assert slow == stored and fast == stored and batched == stored
        assert max(sizes) <= 7 and max(sizes) > 1  # consecutive records share frames
    finally:
        services.close()


async def _ws_call(
    app: Any,
    path: str,
    query: str = "",
    headers: list[Any] | None = None,
    extensions: dict[str, Any] | None = None,
    frames: list[str] | None = None,
) -> list[dict[str, Any]]:
    """Drive the ASGI app with one websocket connection at the protocol level;
    return what the app sent until it closed or sent its first text frame."""
    sent: list[dict[str, Any]] = []
    inbox: asyncio.Queue[dict[str, Any]] = asyncio.Queue()
    await inbox.put({"type": "websocket.connect"})
    for frame in frames or ():  # what the client sends after the handshake
        await inbox.put({"type": "websocket.receive", "text": frame})
    done = asyncio.Event()

    async def receive() -> dict[str, Any]:
        if done.is_set() and inbox.empty():
            return {"type": "websocket.disconnect", "code": 1000}
        try:
            return await asyncio.wait_for(inbox.get(), 0.5)
        except TimeoutError:
            done.set()
            return {"type": "websocket.disconnect", "code": 1000}

    async def send(message: dict[str, Any]) -> None:
        sent.append(message)
        denied = message["type"] == "websocket.http.response.body" and not message.get("more_body")
        if denied or message["type"] in ("websocket.close", "websocket.send"):
            done.set()
            await inbox.put({"type": "websocket.disconnect", "code": 1000})

    scope = {
        "type": "websocket",
        "asgi": {"version": "3.0"},
        "scheme": "ws",
        "path": path,
        "raw_path": path.encode(),
        "query_string": query.encode(),
        "headers": headers or [],
        "client": ("127.0.0.1", 5000),
        "server": ("127.0.0.1", 8000),
        "subprotocols": [],
        "extensions": extensions or {},
        "state": {},
    }
    await asyncio.wait_for(app(scope, receive, send), 10)
    return sent


async def test_the_api_token_guards_run_websockets(tmp_path: Path) -> None:
    settings = Settings(data=tmp_path / "data", api_token="s3cret", local_processes=None)
    services = Services.open(settings)
    try:
        app = create_app(services=services)
        run_id = services.runs.create("mutex", RunOptions(accept_priority=True)).id
        refused = await _ws_call(app, f"/ws/runs/{run_id}")
        assert refused == [{"type": "websocket.close", "code": 4401}]
        wrong = await _ws_call(app, f"/ws/runs/{run_id}", "token=guess")
        assert wrong == [{"type": "websocket.close", "code": 4401}]
        for query, headers in (
            ("token=s3cret", []),
            ("", [(b"authorization", b"Bearer s3cret")]),
        ):
            ok = await _ws_call(app, f"/ws/runs/{run_id}", query, headers)
            assert ok[0]["type"] == "websocket.accept"
            snap = parse_ws_message(ok[1]["text"])
            assert snap.type == "snapshot" and snap.run_id == run_id  # type: ignore[attr-defined]
    finally:
        services.close()


def test_the_exported_message_schema_is_current() -> None:
    path = ROOT / "docs" / "ws-messages.schema.json"
    assert json.loads(path.read_text(encoding="utf-8")) == json_schema(), (
        "regenerate docs/ws-messages.schema.json from backend.api.messages.json_schema()"
    )
    defs = json_schema()["$defs"]
    kinds = {
        d["properties"]["type"].get("const")
        for d in defs.values()
        if "type" in d.get("properties", {})
    }
    assert {"snapshot", "record", "state", "heartbeat", "error"} <= kinds

"""Live records written below ASGI (backend/api/ws_frames.py) on a real
uvicorn server in this process: many clients, plain and batched, get every
stored record once, in order, in whole frames that parse as the published
messages; the direct path is the one used; a client that stops reading is
still dropped (its writes fall back to the ASGI send and its deadline) while
the others go on; the frame bytes match an independent encoder's."""

from __future__ import annotations

import asyncio
import contextlib
import json
import socket
from pathlib import Path
from typing import Any

import pytest
import uvicorn
from websockets.asyncio.client import connect
from websockets.client import ClientProtocol
from websockets.frames import Frame, Opcode
from websockets.http11 import Response
from websockets.uri import parse_uri

from backend.api.app import create_app
from backend.api.messages import parse_ws_message
from backend.api.routes.runs import get_hub
from backend.api.ws_frames import FrameWriter, text_frame, text_frames
from backend.services import Services, Settings
from backend.services.runs import RunOptions
from tests.api.test_ws_hub import LOOP

pytestmark = pytest.mark.anyio

# the hub test's loop, paced (2 ms actions), so the run outlasts a late join
PACED = {
    **LOOP,
    "interpretation": {
        "primitive_tasks": [
            {"place": "work", "actions": [{"name": "tick", "mean_duration_s": 0.002}]}
        ]
    },
}


@contextlib.asynccontextmanager
async def _serve(services: Services) -> Any:
    """uvicorn with the protocol ``rtm serve`` runs, on a free loopback port."""
    app = create_app(services=services)
    sock = socket.create_server(("127.0.0.1", 0))
    config = uvicorn.Config(
        app,
        ws="websockets-sansio",
        ws_per_message_deflate=False,
        log_level="warning",
        lifespan="off",
    )
    server = uvicorn.Server(config)
    task = asyncio.create_task(server.serve(sockets=[sock]))
    while not server.started:
        await asyncio.sleep(0.01)
    try:
        yield app, f"ws://127.0.0.1:{sock.getsockname()[1]}"
    finally:
        server.should_exit = True
        await asyncio.wait_for(task, 20)


async def _follow(url: str) -> list[dict[str, Any]]:
    """Every record of the run, from every record/records frame, until the last."""
    got: list[dict[str, Any]] = []
    async with connect(url, max_queue=None) as ws:
        async for frame in ws:
            msg = parse_ws_message(frame).model_dump()  # whole and valid, or it raises
            if msg["type"] == "record":
                got.append(frame_record(frame))
            elif msg["type"] == "records":
                got.extend(json.loads(frame)["records"])
            if got and got[-1]["type"] == "run_finished":
                return got
    return got


def frame_record(frame: str | bytes) -> dict[str, Any]:
    return dict(json.loads(frame)["record"])


def _until(condition: Any, what: str, bound_s: float = 30.0) -> Any:
    async def wait() -> None:
        end = asyncio.get_running_loop().time() + bound_s
        while not condition():
            assert asyncio.get_running_loop().time() < end, what
            await asyncio.sleep(0.02)

    return wait()


def test_frames_match_an_independent_encoder() -> None:
    """Lengths at each boundary of RFC 6455's three length forms, against
    the websockets library's own frame serializer (server side: unmasked)."""
    for n in (0, 1, 125, 126, 127, 65535, 65536, 70000):
        payload = "é" * (n // 2) + "x" * (n % 2)  # multi-byte UTF-8 too
        expected = Frame(Opcode.TEXT, payload.encode()).serialize(mask=False)
        assert text_frame(payload.encode()) == expected
    assert text_frames(["a", "bc"]) == text_frame(b"a") + text_frame(b"bc")


def test_no_writer_for_a_send_that_is_not_uvicorns() -> None:
    async def send(message: Any) -> None:
        pass

    assert FrameWriter.of(send) is None


async def test_many_clients_get_every_record_in_order_through_direct_writes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    writes: list[int] = []
    original = FrameWriter.write

    def counted(self: FrameWriter, frames: bytes) -> None:
        writes.append(len(frames))
        original(self, frames)

    monkeypatch.setattr(FrameWriter, "write", counted)
    services = Services.open(Settings(data=tmp_path / "data", local_processes=None))
    try:
        net_id = services.nets.create(PACED).id
        run = services.runs.create(net_id, RunOptions(backend="simulated", max_firings=500))
        async with _serve(services) as (app, base):
            hub = get_hub(app)
            urls = [f"{base}/ws/runs/{run.id}?after=0"] * 12
            urls += [f"{base}/ws/runs/{run.id}?after=0&batch=5"] * 4
            clients = [asyncio.create_task(_follow(u)) for u in urls]
            await _until(lambda: len(hub.subscribers.get(run.id, ())) == len(urls), "all joined")
            await services.runs.start(run.id)
            # late joiners catch up from the store while live records flow:
            # direct writes must wait until they have caught up
            await _until(lambda: services.runs.view(run.id).last_seq > 100, "run under way")
            late = [f"{base}/ws/runs/{run.id}?after=0", f"{base}/ws/runs/{run.id}?after=0&batch=3"]
            clients += [asyncio.create_task(_follow(u)) for u in late * 2]
            results = await asyncio.wait_for(asyncio.gather(*clients), 60)
        stored = services.store.records(run.id, limit=100_000)
        assert len(stored) > 1000
        for got in results:
            assert got == stored
        assert writes, "live records went through the ASGI send, not the frame writer"
    finally:
        services.close()


class _Stalled:
    """A websocket client on a raw socket that completes the handshake and
    then reads nothing (a small receive buffer: its window closes soon)."""

    def __init__(self, url: str) -> None:
        self.proto = ClientProtocol(parse_uri(url))
        self.sock = socket.socket()
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        wsuri = parse_uri(url)
        self.sock.connect((wsuri.host, wsuri.port))
        self.proto.send_request(self.proto.connect())
        self.sock.sendall(b"".join(self.proto.data_to_send()))

    def read_all(self, bound_s: float) -> list[Any]:
        """Read until the server ends the connection; the parsed events."""
        self.sock.settimeout(bound_s)
        events: list[Any] = []
        try:
            while data := self.sock.recv(1 << 16):
                self.proto.receive_data(data)
                events += self.proto.events_received()
        finally:
            self.sock.close()
        return events


async def test_a_client_that_stops_reading_is_dropped_and_the_others_go_on(
    tmp_path: Path,
) -> None:
    """Dropped with close code 4408 behind what it was sent, while the run
    and the other clients go on; a dropped client that never reads again is
    aborted (3 send timeouts later) rather than held for ever: reading late,
    it gets the end of the connection without the close frame."""
    services = Services.open(
        Settings(data=tmp_path / "data", local_processes=None, ws_send_timeout_s=1.0)
    )
    try:
        net_id = services.nets.create(LOOP).id
        run = services.runs.create(
            net_id, RunOptions(backend="simulated", time_scale=0.0, max_firings=10_000_000)
        )
        async with _serve(services) as (app, base):
            hub = get_hub(app)
            url = f"{base}/ws/runs/{run.id}?after=0"
            readers = [asyncio.create_task(_follow(url)) for _ in range(3)]
            await _until(lambda: len(hub.subscribers.get(run.id, ())) == 3, "readers joined")
            first = set(hub.subscribers[run.id])
            stalled = [await asyncio.to_thread(_Stalled, url) for _ in range(2)]
            await _until(lambda: len(hub.subscribers.get(run.id, ())) == 5, "stalled joined")
            for sub in [s for s in hub.subscribers[run.id] if s not in first]:
                await _until(lambda sub=sub: sub.writer is not None, "stalled streaming")
                # a small send buffer on the service's side too, so the stall
                # shows after kilobytes rather than the megabytes loopback allows
                sock = sub.writer.transport.get_extra_info("socket")
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4096)
            await services.runs.start(run.id)
            # dropped while the run goes on: the readers stay subscribed
            await _until(lambda: len(hub.subscribers.get(run.id, ())) == 3, "stalled dropped")
            events = await asyncio.to_thread(stalled[0].read_all, 20.0)
            services.runs.stop(run.id, "test", "enough")
            results = await asyncio.wait_for(asyncio.gather(*readers), 60)
            await asyncio.sleep(3.5)  # past the 3 s linger (3 send timeouts)
            # aborted: what the kernel still held, then the end, and not the
            # close frame that waited behind the service's buffer
            await asyncio.to_thread(stalled[1].read_all, 20.0)
            assert stalled[1].proto.close_rcvd is None
        stored = services.store.records(run.id, limit=10_000_000)
        for got in results:
            assert got == stored
        assert isinstance(events[0], Response) and events[0].status_code == 101
        frames = [e for e in events[1:] if isinstance(e, Frame)]
        texts = [f for f in frames if f.opcode is Opcode.TEXT]
        assert texts and parse_ws_message(texts[0].data.decode()).type == "snapshot"
        # what it had been sent before the drop: whole frames, a gapless
        # prefix, then the close frame with the reason
        seqs = [
            frame_record(f.data)["seq"]
            for f in texts[1:]
            if parse_ws_message(f.data.decode()).type == "record"
        ]
        assert seqs == list(range(1, len(seqs) + 1)) and len(seqs) < len(stored)
        assert frames[-1].opcode is Opcode.CLOSE
        assert stalled[0].proto.close_rcvd is not None
        assert stalled[0].proto.close_rcvd.code == 4408
        assert "no message taken in 1 s" in stalled[0].proto.close_rcvd.reason
    finally:
        services.close()


class _Wire:
    """A connection seen from the hub: ASGI sends and direct writes land on
    one ordered wire; ``paused`` is a full transport (not ready, and an ASGI
    send waits until ``gate`` opens)."""

    def __init__(self) -> None:
        self.messages: list[str] = []
        self.paused = False
        self.gate = asyncio.Event()
        self.gate.set()
        self.direct = 0

    def ready(self) -> bool:
        return not self.paused

    def write(self, frames: bytes) -> None:
        self.direct += 1
        i = 0
        while i < len(frames):  # RFC 6455 section 5.2, decoded independently
            assert frames[i] == 0x81, "a whole, final text frame"
            n, i = frames[i + 1] & 0x7F, i + 2
            if n == 126:
                n, i = int.from_bytes(frames[i : i + 2], "big"), i + 2
            elif n == 127:
                n, i = int.from_bytes(frames[i : i + 8], "big"), i + 8
            self.messages.append(frames[i : i + n].decode())
            i += n

    async def send(self, text: str) -> None:
        await self.gate.wait()
        self.messages.append(text)

    def states(self) -> list[str]:
        return [m["state"] for m in map(json.loads, self.messages) if m["type"] == "state"]

    def records(self) -> list[dict[str, Any]]:
        out: list[dict[str, Any]] = []
        for text in self.messages:
            msg = json.loads(text)
            out += msg["records"] if msg["type"] == "records" else [msg.get("record")]
        return [r for r in out if r is not None]


async def test_direct_writes_wait_until_a_resumed_client_has_caught_up(tmp_path: Path) -> None:
    """The moment a full transport drains, the hub may publish before the
    stream task has sent what queued meanwhile: those records must not
    overtake the queue (nor the store catch-up after an overflow)."""
    from backend.api.hub import Hub

    services = Services.open(Settings(data=tmp_path / "data", local_processes=None))
    try:
        hub = Hub(services, max_queue=20, page=16)
        net_id = services.nets.create(PACED).id
        run = services.runs.create(net_id, RunOptions(backend="simulated", max_firings=400))
        wires = [_Wire(), _Wire()]
        subs = [hub.subscribe(run.id, after=0)[0], hub.subscribe(run.id, after=0, batch=4)[0]]
        streams = [
            asyncio.create_task(hub.stream(sub, wire.send, wire))  # type: ignore[arg-type]
            for sub, wire in zip(subs, wires, strict=True)
        ]
        await services.runs.start(run.id)
        last = lambda: services.runs.view(run.id).last_seq  # noqa: E731
        await _until(lambda: last() > 40, "direct writes under way")
        for wire in wires:  # the transport fills: sends wait, writes stop
            wire.paused = True
            wire.gate.clear()
        mark = last()
        await _until(lambda: last() > mark + 60, "records queued and overflowed")
        for wire in wires:  # it drains; the stream tasks have not run yet
            wire.paused = False
        mark = last()
        await _until(lambda: last() > mark + 10, "publishes while the queue waits")
        for wire in wires:
            wire.gate.set()
        await _until(lambda: services.runs.view(run.id).state == "finished", "run finished")
        stored = services.store.records(run.id, limit=100_000)
        await _until(lambda: all(w.records() == stored for w in wires), "all delivered", 10)
        assert all(w.direct > 0 for w in wires)
        # the run's last state reaches each client, whichever path carried it
        await _until(lambda: all(w.states()[-1:] == ["finished"] for w in wires), "last state", 10)
        assert all(len(w.states()) > 1 for w in wires)
        for task in streams:
            task.cancel()
        await asyncio.gather(*streams, return_exceptions=True)
    finally:
        services.close()


async def test_a_publish_off_the_event_loop_only_queues(tmp_path: Path) -> None:
    """A publish from a worker thread (no running loop there) touches no
    transport: the records queue for the stream task, none is lost."""
    from backend.api.hub import Hub

    services = Services.open(Settings(data=tmp_path / "data", local_processes=None))
    try:
        hub = Hub(services)
        run = services.runs.create("mutex", RunOptions(backend="simulated", accept_priority=True))
        sub, snap = hub.subscribe(run.id, after=None)
        wire = _Wire()
        sub.writer = wire  # type: ignore[assignment]  # live, as if streaming
        seq = snap.last_seq
        records = [{"seq": seq + 1, "type": "note"}, {"seq": seq + 2, "type": "note"}]
        state = lambda: services.runs.state_message(run.id)  # noqa: E731
        await asyncio.to_thread(hub.publish, run.id, records, state)  # type: ignore[arg-type]
        assert wire.direct == 0
        assert [s for s, _ in sub.queue] == [seq + 1, seq + 2]
        hub.publish(run.id, [{"seq": seq + 3, "type": "note"}], state)  # type: ignore[list-item]
        assert wire.direct == 0  # queued records first: not live, so queued too
        assert [s for s, _ in sub.queue] == [seq + 1, seq + 2, seq + 3]
    finally:
        services.close()

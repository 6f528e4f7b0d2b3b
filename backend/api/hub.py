"""Fan-out of run records to websocket clients.

Each client is a :class:`Subscriber` with its own cursor (the last ``seq``
it was sent), its own bounded queue of live records and one slot for the
newest ``state`` message. :meth:`Hub.publish` is called by the run manager
right after records are written to the store; it only appends to queues and
never waits, so a slow client cannot slow the run or other clients. When a
client's queue overflows, its live records are discarded and it catches up
from the store instead (records are written before they are published, so
the store has everything up to the newest published ``seq``): records are
never dropped, memory stays bounded, and a reconnect with ``after=SEQ``
uses the same path. ``state`` messages coalesce: a client gets the newest.

A client that is live (nothing queued, its cursor at the newest published
``seq``) on a connection with a :class:`~backend.api.ws_frames.FrameWriter`
gets a publish's records without its stream task: the frames are built
once per publish (per batch size, with the state message when it is due)
and written to its transport in one write, in the publisher's call. Anything else (catching up, a paused
transport, a connection without a writer) goes through the queue and the
stream task's ASGI sends, which carry the slow-client deadline.
"""

from __future__ import annotations

import asyncio
import json
import time
from collections import deque
from collections.abc import Callable
from typing import Any

from pydantic import JsonValue

from backend.api.messages import Heartbeat, Snapshot
from backend.api.ws_frames import FrameWriter, text_frames
from backend.services import Services
from backend.services.run_views import StateMsg


def _message(encoded: list[str], batch: bool) -> str:
    """``record`` (one) or ``records`` (``batch``) message of encoded records
    (backend.api.messages.RecordMsg / RecordsMsg). Each record is encoded once
    for every client, so the frame is put together from those texts rather
    than re-encoded per client through the model (tests validate every frame
    against the models)."""
    if batch:
        return '{"type": "records", "records": [' + ", ".join(encoded) + "]}"
    return '{"type": "record", "record": ' + encoded[0] + "}"


def _messages(encoded: list[tuple[int, str]], batch: int) -> list[str]:
    """The messages of consecutive encoded records: one each, or ``records``
    messages of up to ``batch``, as the stream task would send them."""
    texts = [text for _, text in encoded]
    if not batch:
        return [_message([text], False) for text in texts]
    return [_message(texts[i : i + batch], True) for i in range(0, len(texts), batch)]


def _consecutive_after(
    queue: deque[tuple[int, str]], cursor: int, most: int
) -> list[tuple[int, str]]:
    """Take from the queue's front the records ``cursor + 1, cursor + 2, ...``
    (at most ``most``), dropping older ones already sent; empty when the
    front is past a gap (the store fills it first) or the queue is empty."""
    while queue and queue[0][0] <= cursor:
        queue.popleft()
    run: list[tuple[int, str]] = []
    while queue and len(run) < most and queue[0][0] == cursor + 1 + len(run):
        run.append(queue.popleft())
    return run


class Subscriber:
    def __init__(self, run_id: str, cursor: int, high: int, max_queue: int, batch: int = 0) -> None:
        self.run_id = run_id
        self.batch = batch  # 0: one record per message; n: up to n per ``records`` message
        self.cursor = cursor
        self.high = high  # newest seq known to be in the store
        self.queue: deque[tuple[int, str]] = deque()  # (seq, encoded record)
        self.max_queue = max_queue
        self.state: str | None = None  # the newest state message, encoded
        self.state_sent_at = 0.0
        self.last_sent = 0.0  # loop time of the last message, for heartbeats
        self.wake = asyncio.Event()
        self.overflows = 0
        self.writer: FrameWriter | None = None  # set while the stream runs

    def live_after(self, seq: int) -> bool:
        """Whether the next record this client needs is ``seq + 1`` and
        nothing is queued or being sent before it (the stream task moves the
        cursor only after a send returns)."""
        return not self.queue and self.cursor == self.high == seq

    def offer(self, records: list[tuple[int, str]], state: str | None) -> None:
        if records:
            self.high = max(self.high, records[-1][0])
            if len(self.queue) + len(records) > self.max_queue:
                self.queue.clear()  # catch up from the store instead
                self.overflows += 1
            else:
                self.queue.extend(records)
            self.wake.set()
        if state is not None:
            self.offer_state(state)

    def offer_state(self, state: str) -> None:
        """Keep the newest state; wake the stream task only for the first one
        pending (it then sleeps until that one is due: one wake per state
        interval, not one per publish)."""
        first = self.state is None
        self.state = state
        if first:
            self.wake.set()

    def sent_direct(self, last_seq: int, now: float) -> None:
        self.cursor = self.high = last_seq
        self.last_sent = now


class Hub:
    """Subscribers per run; registered with the run manager as a listener."""

    def __init__(
        self,
        services: Services,
        max_queue: int = 5000,
        heartbeat_s: float | None = None,
        page: int = 500,
        state_interval_s: float = 0.1,
    ) -> None:
        self.services = services
        self.max_queue = max_queue
        self.state_interval_s = state_interval_s
        self.heartbeat_s = heartbeat_s or services.settings.ws_heartbeat_s
        self.page = page
        self.subscribers: dict[str, set[Subscriber]] = {}
        services.runs.add_listener(self.publish)

    def publish(
        self, run_id: str, records: list[dict[str, JsonValue]], state: Callable[[], StateMsg]
    ) -> None:
        subs = self.subscribers.get(run_id)
        if not subs:
            return
        # encoded once for every client
        encoded = [(r["seq"], json.dumps(r)) for r in records]
        state_text = state().model_dump_json()
        if not encoded:
            for sub in subs:
                sub.offer_state(state_text)
            return
        first, last = encoded[0][0], encoded[-1][0]
        consecutive = last - first == len(encoded) - 1
        try:
            now = asyncio.get_running_loop().time()
        except RuntimeError:  # not on the event loop: queue only, touch no transport
            for sub in subs:
                sub.offer(encoded, state_text)
            return
        # (batch size, with the state) -> this publish's frames, built once
        frames: dict[tuple[int, bool], bytes] = {}
        for sub in subs:
            writer = sub.writer
            if consecutive and writer is not None and sub.live_after(first - 1) and writer.ready():
                # the state goes in the same write when it is due (records
                # first, as the stream task sends them); else it waits there
                due = now - sub.state_sent_at >= self.state_interval_s
                data = frames.get((sub.batch, due))
                if data is None:
                    texts = _messages(encoded, sub.batch) + ([state_text] if due else [])
                    data = frames[(sub.batch, due)] = text_frames(texts)
                writer.write(data)
                sub.sent_direct(last, now)
                if due:
                    sub.state, sub.state_sent_at = None, now
                else:
                    sub.offer_state(state_text)
            else:
                sub.offer(encoded, state_text)

    def subscribe(
        self, run_id: str, after: int | None, batch: int = 0
    ) -> tuple[Subscriber, Snapshot]:
        """Register a client and take its snapshot in one step (no await in
        between, so no record can fall between the snapshot and the stream)."""
        status = self.services.runs.state_message(run_id)
        snap = Snapshot.model_validate(status.model_dump(exclude={"type"}))
        last = snap.last_seq
        cursor = last if after is None else max(0, min(after, last))
        sub = Subscriber(run_id, cursor, last, self.max_queue, batch)
        self.subscribers.setdefault(run_id, set()).add(sub)
        return sub, snap

    def unsubscribe(self, sub: Subscriber) -> None:
        subs = self.subscribers.get(sub.run_id)
        if subs is not None:
            subs.discard(sub)
            if not subs:
                del self.subscribers[sub.run_id]

    async def stream(
        self, sub: Subscriber, send: Callable[[str], Any], writer: FrameWriter | None = None
    ) -> None:
        """Send records after the cursor in order, then the newest state (at
        most one every ``state_interval_s``), and a heartbeat when idle,
        until ``send`` raises (the client went away). With a ``writer``,
        :meth:`publish` writes live records itself while this task waits."""
        try:
            await self._stream(sub, send, writer)
        finally:
            sub.writer = None

    async def _stream(
        self, sub: Subscriber, send: Callable[[str], Any], writer: FrameWriter | None
    ) -> None:
        runs = self.services.runs
        loop = asyncio.get_running_loop()
        sub.last_sent = loop.time()
        sub.writer = writer
        while True:
            # Cleared before draining: a publish during one of the sends below
            # sets it again, so the wait at the end cannot miss it.
            sub.wake.clear()
            while True:
                if sub.cursor < sub.high and (not sub.queue or sub.queue[0][0] > sub.cursor + 1):
                    page = runs.stored_records(sub.run_id, after=sub.cursor, limit=self.page)
                    if not page:  # defensive: never spin on a store that has less
                        sub.high = sub.cursor
                    if page and writer is not None and writer.ready():
                        # caught up in one write a page (and a yield), not a send a frame
                        encoded = [(r["seq"], json.dumps(r)) for r in page]
                        writer.write(text_frames(_messages(encoded, sub.batch)))
                        sub.cursor = page[-1]["seq"]
                        sub.last_sent = loop.time()
                        await asyncio.sleep(0)
                        continue
                    step = sub.batch or 1
                    for i in range(0, len(page), step):
                        chunk = page[i : i + step]
                        await send(_message([json.dumps(r) for r in chunk], sub.batch > 0))
                        sub.cursor = chunk[-1]["seq"]
                    sub.last_sent = loop.time()
                    continue
                if sub.queue and writer is not None and writer.ready():
                    run = _consecutive_after(sub.queue, sub.cursor, self.page)
                    if run:
                        writer.write(text_frames(_messages(run, sub.batch)))
                        sub.cursor = run[-1][0]
                        sub.last_sent = loop.time()
                        await asyncio.sleep(0)
                        continue
                if sub.queue:
                    seq, text = sub.queue.popleft()
                    if seq <= sub.cursor:
                        continue
                    if seq != sub.cursor + 1:  # a gap: the store fills it first
                        sub.queue.appendleft((seq, text))
                        continue
                    texts = [text]
                    while len(texts) < sub.batch and sub.queue and sub.queue[0][0] == seq + 1:
                        seq, text = sub.queue.popleft()
                        texts.append(text)
                    await send(_message(texts, sub.batch > 0))
                    sub.cursor = seq
                    sub.last_sent = loop.time()
                    continue
                break
            now = loop.time()
            if sub.state is not None and now - sub.state_sent_at >= self.state_interval_s:
                state, sub.state = sub.state, None
                sub.state_sent_at = sub.last_sent = now
                await send(state)
                continue
            if sub.state is not None:
                timeout = sub.state_sent_at + self.state_interval_s - now
            else:
                timeout = sub.last_sent + self.heartbeat_s - now
            try:
                await asyncio.wait_for(sub.wake.wait(), max(0.0, timeout))
            except TimeoutError:
                # direct writes move last_sent without waking this task
                idle = loop.time() - sub.last_sent >= self.heartbeat_s
                if sub.state is None and idle:
                    await send(Heartbeat(t=time.time()).model_dump_json())
                    sub.last_sent = loop.time()

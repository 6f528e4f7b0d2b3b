"""Runs: create, start, pause, resume, stop, step, tokens, breakpoints,
records (paged), replayed markings, and the run websocket."""

from __future__ import annotations

import asyncio
import contextlib
from typing import Annotated

from fastapi import APIRouter, Body, FastAPI, Query, WebSocket, WebSocketDisconnect
from pydantic import BaseModel, ConfigDict, Field, JsonValue

from backend.api.deps import ServicesDep
from backend.api.hub import Hub
from backend.api.messages import ErrorMsg
from backend.api.ws_limits import FRAME_WRITER
from backend.services import NotFound
from backend.services.run_views import MarkingAt, RunSummary, RunView
from backend.services.runs import RunOptions

router = APIRouter(tags=["runs"])

WHO = "api"


class RunCreate(RunOptions):
    """``{"net_id": ...}`` and, optionally, how the run executes."""

    net_id: str = Field(min_length=1, max_length=200)


class OperatorNote(BaseModel):
    model_config = ConfigDict(extra="forbid")

    reason: str = Field(default="", max_length=2000)
    suspend: bool = Field(default=False, description="pause only: suspend running actions")


class TokenChange(BaseModel):
    model_config = ConfigDict(extra="forbid")

    place: str = Field(min_length=1, max_length=200)
    delta: int = Field(description="+n inserts, -n removes tokens", ge=-1000, le=1000)
    reason: str = Field(min_length=1, max_length=2000)
    force: bool = Field(default=False, description="allow a place that is not a control place")


class Breakpoint(BaseModel):
    model_config = ConfigDict(extra="forbid")

    element: str = Field(min_length=1, max_length=200)
    enabled: bool = True


class FenceClear(BaseModel):
    model_config = ConfigDict(extra="forbid")

    request_id: str | None = Field(
        default=None, min_length=1, max_length=200, description="one fence (default: all)"
    )
    reason: str = Field(min_length=1, max_length=2000, description="why the action is known gone")


NoteBody = Annotated[OperatorNote | None, Body()]


def get_hub(app: FastAPI) -> Hub:
    """The app's websocket hub, made on first use."""
    hub = getattr(app.state, "hub", None)
    if hub is None:
        hub = app.state.hub = Hub(app.state.services)
    return hub


@router.get("/api/runs")
def list_runs(services: ServicesDep, net_id: str | None = None) -> list[RunSummary]:
    return services.runs.list(net_id)


@router.post("/api/runs", status_code=201)
def create_run(body: RunCreate, services: ServicesDep) -> RunView:
    options = RunOptions.model_validate(body.model_dump(exclude={"net_id"}))
    return services.runs.create(body.net_id, options)


@router.get("/api/runs/{run_id}")
async def get_run(run_id: str, services: ServicesDep) -> RunView:
    # async, so it runs on the event loop: the view flushes the live run's
    # pending records, which from a worker thread raced the loop's own flush
    # (the same records written twice: "record seq N is not after M").
    return services.runs.view(run_id)


@router.post("/api/runs/{run_id}/start")
async def start_run(run_id: str, services: ServicesDep) -> RunView:
    return await services.runs.start(run_id)


@router.post("/api/runs/{run_id}/pause")
async def pause_run(run_id: str, services: ServicesDep, body: NoteBody = None) -> RunView:
    note = body or OperatorNote()
    return services.runs.pause(run_id, WHO, note.reason or "pause", suspend=note.suspend)


@router.post("/api/runs/{run_id}/resume")
async def resume_run(run_id: str, services: ServicesDep, body: NoteBody = None) -> RunView:
    note = body or OperatorNote()
    return await services.runs.resume(run_id, WHO, note.reason or "resume")


@router.post("/api/runs/{run_id}/stop")
async def stop_run(run_id: str, services: ServicesDep, body: NoteBody = None) -> RunView:
    note = body or OperatorNote()
    return services.runs.stop(run_id, WHO, note.reason or "stop")


@router.post("/api/runs/{run_id}/step")
async def step_run(run_id: str, services: ServicesDep, body: NoteBody = None) -> RunView:
    note = body or OperatorNote()
    return services.runs.step(run_id, WHO, note.reason or "step")


@router.post("/api/runs/{run_id}/fences/clear")
async def clear_fences(run_id: str, body: FenceClear, services: ServicesDep) -> RunView:
    """Lift fences of requests whose task server was lost (docs/execution.md, "Fencing")."""
    return services.runs.clear_fences(run_id, body.request_id, WHO, body.reason)


@router.post("/api/runs/{run_id}/tokens")
async def change_tokens(run_id: str, body: TokenChange, services: ServicesDep) -> RunView:
    if body.delta == 0:
        from backend.petri.errors import NetError

        raise NetError("delta", "must be a non-zero number of tokens (+1 inserts, -1 removes)")
    return services.runs.tokens(run_id, body.place, body.delta, WHO, body.reason, body.force)


@router.post("/api/runs/{run_id}/breakpoints")
async def set_breakpoint(run_id: str, body: Breakpoint, services: ServicesDep) -> RunView:
    return services.runs.breakpoint(run_id, body.element, body.enabled)


@router.get("/api/runs/{run_id}/records")
async def run_records(
    run_id: str,
    services: ServicesDep,
    after: int = Query(default=0, ge=0, le=2**62),
    limit: int = Query(default=1000, ge=1, le=10_000),
) -> list[dict[str, JsonValue]]:
    return services.runs.records(run_id, after, limit)


@router.get("/api/runs/{run_id}/marking")
async def run_marking(
    run_id: str, services: ServicesDep, seq: int = Query(ge=1, le=2**62)
) -> MarkingAt:
    return services.runs.marking_at(run_id, seq)


@router.websocket("/ws/runs/{run_id}")
async def run_socket(websocket: WebSocket, run_id: str) -> None:
    hub = get_hub(websocket.app)
    await websocket.accept()
    raw = websocket.query_params.get("after")
    after: int | None = None
    if raw is not None:
        try:
            after = int(raw)
            if after < 0:
                raise ValueError
        except ValueError:
            await _refuse(websocket, "invalid_request", f"after={raw!r}: must be an integer >= 0")
            return
    raw_batch = websocket.query_params.get("batch", "0")
    try:
        batch = int(raw_batch)
        if not 0 <= batch <= 1000:
            raise ValueError
    except ValueError:
        await _refuse(websocket, "invalid_request", f"batch={raw_batch!r}: must be in 0..1000")
        return
    try:
        sub, snapshot = hub.subscribe(run_id, after, batch)
    except NotFound as err:
        await _refuse(websocket, "not_found", str(err), close=4404)
        return
    try:
        await websocket.send_text(snapshot.model_dump_json())
        writer = websocket.scope.get(FRAME_WRITER)  # live records below ASGI, if it can
        streamer = asyncio.create_task(hub.stream(sub, websocket.send_text, writer))
        reader = asyncio.create_task(_drain_client(websocket))
        done, pending = await asyncio.wait({streamer, reader}, return_when=asyncio.FIRST_COMPLETED)
        for task in pending:
            task.cancel()
        for task in (*done, *pending):
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task
    except (WebSocketDisconnect, RuntimeError):
        pass
    finally:
        hub.unsubscribe(sub)
        with contextlib.suppress(Exception):
            await websocket.close()


async def _drain_client(websocket: WebSocket) -> None:
    """Read (and ignore) what the client sends, to notice when it leaves."""
    while True:
        message = await websocket.receive()
        if message["type"] == "websocket.disconnect":
            return


async def _refuse(websocket: WebSocket, code: str, message: str, close: int = 1008) -> None:
    await websocket.send_text(ErrorMsg(code=code, message=message).model_dump_json())
    await websocket.close(code=close)

"""The PN Task Server (paper IV.B, Fig. 4) over websockets.

Connection level (the Message Analyzer): every connection must open with a
``hello`` carrying the protocol version and the shared secret token; the
server answers ``welcome`` or an ``error`` and closes. Execution level (Wait
Execution): each ``execute`` runs in its own asyncio task
(:class:`~backend.taskserver.runner.ActionRun`), so several actions run
concurrently on one server; events, progress and the final status go back
on the connection that owns the request, in order.

Requests are idempotent by id: a repeated ``execute`` with a known id never
starts the command again; it gets ``started`` (still running) or the stored
``finished`` (done), both flagged ``duplicate``. Heartbeats go both ways; a
client silent for ``dead_after_s`` is dropped, and the actions it owns are
cancelled (a robot never keeps moving for a supervisor that is gone).

On Linux a warden process (:mod:`backend.taskserver.warden`) holds the
server's lease: the server renews it from its event loop every third of the
lease, and the warden kills every action when the server dies or
stops renewing (frozen, stuck), so no action outlives its server's
control. The server is also a child subreaper: descendants of an action
whose parent ended are re-parented to the server, not to init, and stay
where the server (and the warden's tag) can find them.
"""

from __future__ import annotations

import asyncio
import contextlib
import ctypes
import hmac
import os
import secrets
import sys
from collections import OrderedDict
from collections.abc import Callable, Coroutine
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from pydantic import BaseModel
from websockets.asyncio.server import ServerConnection, serve
from websockets.exceptions import ConnectionClosed

from backend.taskserver import protocol as M
from backend.taskserver.config import ConfigError, TaskConfig, build_argv, checked_parameters
from backend.taskserver.reaper import OrphanReaper
from backend.taskserver.runner import ActionRun
from backend.taskserver.warden import SERVICE_TAG_ENV, TAG_ENV, Warden

if TYPE_CHECKING:  # imported on first use: rosbags and zenoh only when needed
    from backend.taskserver.ros2_actions import Ros2Connections, Ros2Run

HELLO_TIMEOUT_S = 5.0
PR_SET_CHILD_SUBREAPER = 36


def _become_subreaper() -> None:
    """prctl(PR_SET_CHILD_SUBREAPER): orphaned descendants come to this process."""
    with contextlib.suppress(Exception):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0)


class _Conn:
    """One client connection with an ordered outgoing queue."""

    def __init__(self, ws: ServerConnection) -> None:
        self.ws = ws
        self.queue: asyncio.Queue[BaseModel | None] = asyncio.Queue()
        self.alive = True

    def send(self, msg: BaseModel) -> None:
        if self.alive:
            self.queue.put_nowait(msg)

    async def pump(self) -> None:
        while True:
            msg = await self.queue.get()
            if msg is None:
                return
            try:
                await self.ws.send(M.encode(msg))
            except ConnectionClosed:
                self.alive = False
                return


@dataclass
class _Request:
    id: str
    action: str
    run: ActionRun | Ros2Run
    owner: _Conn
    task: asyncio.Task[None] | None = None
    done: bool = False
    extra: dict[str, object] = field(default_factory=dict)


class TaskServer:
    """Serves the actions of one task description file."""

    def __init__(self, config: TaskConfig, token: str, log: Callable[[str], None] | None = None):
        self.config = config
        self.token = token
        self.log = log or (lambda line: print(line, file=sys.stderr, flush=True))
        self.running: dict[str, _Request] = {}
        self.results: OrderedDict[str, M.Finished] = OrderedDict()
        self.executions = 0
        self._tasks: set[asyncio.Task[None]] = set()
        self.warden: Warden | None = None
        self.reaper: OrphanReaper | None = None
        self._lease: asyncio.Task[None] | None = None
        self.tag = secrets.token_hex(8)
        self.ros2: Ros2Connections | None = None  # opened on the first ROS 2 action

    def _spawn(self, coro: Coroutine[object, object, None]) -> None:
        # The kill grace must not block the message loop; keep a reference.
        task = asyncio.create_task(coro)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    # -------------------------------------------------------------- serving
    async def serve(
        self,
        host: str = "127.0.0.1",
        port: int = 0,
        ready: Callable[[str], None] | None = None,
        stop: asyncio.Event | None = None,
    ) -> None:
        """Listen until ``stop`` is set (forever without one)."""
        self._guard()
        try:
            async with serve(
                self._handle, host, port, ping_interval=None, max_size=1 << 20
            ) as server:
                sock = next(iter(server.sockets))
                bound = sock.getsockname()
                url = f"ws://{host}:{bound[1]}"
                if ready is not None:
                    ready(url)
                await (stop.wait() if stop is not None else asyncio.Future())
                for req in list(self.running.values()):
                    await req.run.cancel()
        finally:
            if self._lease is not None:
                self._lease.cancel()
            if self.warden is not None:
                await asyncio.to_thread(self.warden.close)

    def _guard(self) -> None:
        """Become a subreaper and start the warden and its lease (Linux), once.

        Called by :meth:`serve` and, for a transport that drives the server
        without it, at the first execute.
        """
        if self.warden is not None or not sys.platform.startswith("linux"):
            return
        _become_subreaper()
        self.reaper = OrphanReaper()
        self.warden = Warden(self.tag)
        self._lease = asyncio.create_task(self._renew_lease(self.warden))

    async def _renew_lease(self, warden: Warden) -> None:
        """Renew the warden's lease from the event loop, three times per lease:
        a loop that stops running (SIGSTOP, a blocking call) stops renewing."""
        lease_s = self.config.server.effective_lease_s
        while True:
            warden.renew(lease_s)
            self._sweep()
            await asyncio.sleep(lease_s / 3)

    def _sweep(self) -> None:
        """End and reap the orphans of ended actions (the server is their subreaper)."""
        if self.reaper is not None:
            keep = frozenset({self.warden.proc.pid} if self.warden is not None else ())
            self.reaper.sweep(set(self.running), keep)

    async def _handle(self, ws: ServerConnection) -> None:
        conn = _Conn(ws)
        peer = ws.remote_address
        try:
            frame = await asyncio.wait_for(ws.recv(), HELLO_TIMEOUT_S)
            hello = M.parse_message(frame)
        except (TimeoutError, ConnectionClosed):
            return
        except M.ProtocolError as err:
            await self._refuse(ws, "bad_message", f"first message: {err.problem}")
            return
        answer = self.admit(hello)
        if isinstance(answer, M.Error):
            if answer.code == "unauthorized":
                self.log(f"refused connection from {peer}: wrong token")
            await self._refuse(ws, answer.code, answer.message)
            return
        conn.send(answer)
        spec = self.config.server
        pump = asyncio.create_task(conn.pump())
        beat = asyncio.create_task(self._beat(conn))
        try:
            while True:
                try:
                    frame = await asyncio.wait_for(ws.recv(), spec.dead_after_s)
                except TimeoutError:
                    self.log(f"client {peer} silent for {spec.dead_after_s:g} s: dropped")
                    break
                except ConnectionClosed:
                    break
                try:
                    msg = M.parse_message(frame)
                except M.ProtocolError as err:
                    conn.send(M.Error(code="bad_message", message=err.problem))
                    continue
                await self._on_message(conn, msg)
        finally:
            conn.alive = False
            beat.cancel()
            conn.queue.put_nowait(None)
            with contextlib.suppress(Exception):
                await asyncio.wait_for(pump, 1.0)
            for req in list(self.running.values()):
                if req.owner is conn:
                    self.log(f"client {peer} gone: cancelling {req.id}")
                    self._spawn(req.run.cancel())
            ws.transport.abort() if ws.transport is not None else None

    def admit(self, hello: BaseModel) -> M.Welcome | M.Error:
        """The answer to a session's first message: ``welcome``, or the refusal.

        Every transport opens a session with it (one check of the version and
        the token, in constant time).
        """
        if not isinstance(hello, M.Hello):
            return M.Error(code="bad_message", message="the first message must be hello")
        if hello.version != M.PROTOCOL_VERSION:
            return M.Error(
                code="version_mismatch",
                message=f"protocol version {hello.version} not supported "
                f"(server speaks {M.PROTOCOL_VERSION})",
            )
        if not hmac.compare_digest(hello.token.encode(), self.token.encode()):
            return M.Error(code="unauthorized", message="wrong token")
        spec = self.config.server
        self._guard()  # the lease it announces must be held
        return M.Welcome(
            server=spec.name,
            heartbeat_s=spec.heartbeat_s,
            dead_after_s=spec.dead_after_s,
            actions=[
                M.ActionInfo(
                    name=a.name,
                    task=a.primitive_task,
                    suspendable=a.suspendable,
                    parameters=sorted(a.parameters),
                    kill_grace_s=a.kill_grace_s,
                )
                for a in self.config.action
            ],
            lease_s=spec.effective_lease_s if self.warden is not None else None,
        )

    @staticmethod
    async def _refuse(ws: ServerConnection, code: str, message: str) -> None:
        with contextlib.suppress(ConnectionClosed):
            await ws.send(M.encode(M.Error(code=code, message=message)))  # type: ignore[arg-type]
            await ws.close(1008, message[:100])

    async def _beat(self, conn: _Conn) -> None:
        while conn.alive:
            await asyncio.sleep(self.config.server.heartbeat_s)
            conn.send(M.Heartbeat())

    # ------------------------------------------------------------ messages
    async def _on_message(self, conn: _Conn, msg: BaseModel) -> None:
        if isinstance(msg, M.Heartbeat):
            return
        if isinstance(msg, M.Execute):
            self._execute(conn, msg)
        elif isinstance(msg, M.Cancel | M.Suspend | M.Resume):
            await self._control(conn, msg)
        else:
            conn.send(
                M.Error(code="bad_message", message=f"unexpected message {msg.type!r}")  # type: ignore[attr-defined]
            )

    def _execute(self, conn: _Conn, msg: M.Execute) -> None:
        if msg.id in self.running:
            req = self.running[msg.id]
            req.owner = conn  # a reconnecting client takes its request back
            conn.send(M.Started(id=msg.id, duplicate=True))
            return
        if msg.id in self.results:
            conn.send(self.results[msg.id].model_copy(update={"duplicate": True}))
            return
        spec = self.config.find(msg.action)
        name = self.config.server.name
        if spec is None:
            conn.send(
                M.Error(
                    code="unknown_action",
                    id=msg.id,
                    message=f"action {msg.action!r} is not declared on task server {name!r}",
                )
            )
            return
        if msg.task and spec.primitive_task and msg.task != spec.primitive_task:
            conn.send(
                M.Error(
                    code="unknown_action",
                    id=msg.id,
                    message=f"action {msg.action!r} translates primitive task "
                    f"{spec.primitive_task!r}, not {msg.task!r}",
                )
            )
            return
        try:
            if spec.kind == "command":
                argv = build_argv(self.config, spec, msg.parameters, msg.id)
            else:
                values = {n: v for n, (v, _) in checked_parameters(spec, msg.parameters).items()}
        except ConfigError as err:
            conn.send(M.Error(code="bad_parameter", id=msg.id, message=str(err)))
            return
        self._guard()
        env = dict(os.environ) if spec.inherit_env else {"PATH": os.environ.get("PATH", "")}
        env.update(spec.env)
        env["RTM_REQUEST_ID"] = msg.id
        env[TAG_ENV] = self.tag  # how the warden finds descendants that left the group
        if SERVICE_TAG_ENV in os.environ:  # and how a restarted rtm serve finds them
            env[SERVICE_TAG_ENV] = os.environ[SERVICE_TAG_ENV]
        cwd = os.path.join(self.config.config_dir, spec.cwd or ".")
        rid = msg.id
        holder: dict[str, _Request] = {}

        def on_event(event: str) -> None:
            holder["r"].owner.send(M.EventMsg(id=rid, event=event))

        def on_progress(fraction: float | None, message: str | None) -> None:
            holder["r"].owner.send(M.Progress(id=rid, fraction=fraction, message=message))

        run: ActionRun | Ros2Run
        if spec.kind == "command":
            run = ActionRun(
                spec, argv, cwd, env, on_event, on_progress, warden=self.warden, reaper=self.reaper
            )
        else:  # a ROS 2 action or service (backend.taskserver.ros2_actions)
            run = self._ros2().run(spec, values, on_event, on_progress)
        req = _Request(rid, spec.name, run, conn)
        holder["r"] = req
        self.running[rid] = req
        self.executions += 1
        conn.send(M.Started(id=rid))
        req.task = asyncio.create_task(self._run(req))

    def _ros2(self) -> Ros2Connections:
        if self.ros2 is None:
            from backend.taskserver.ros2_actions import Ros2Connections

            self.ros2 = Ros2Connections(self.config.config_dir)
        return self.ros2

    async def _run(self, req: _Request) -> None:
        try:
            result = await req.run.run()
        except Exception as err:  # never let one action take the server down
            self.log(f"request {req.id}: internal error {err!r}")
            from backend.taskserver.runner import RunResult

            result = RunResult("error", 0.0, message=f"task server internal error: {err}")
        fin = M.Finished(
            id=req.id,
            status=result.status,  # type: ignore[arg-type]
            duration_s=result.duration_s,
            cost=result.cost,
            exit_code=result.exit_code,
            message=result.message,
        )
        self.results[req.id] = fin
        while len(self.results) > self.config.server.keep_results:
            self.results.popitem(last=False)
        self.running.pop(req.id, None)
        req.owner.send(fin)
        self._sweep()

    async def _control(self, conn: _Conn, msg: M.Cancel | M.Suspend | M.Resume) -> None:
        op = msg.type
        req = self.running.get(msg.id)
        if req is None:
            why = "already finished" if msg.id in self.results else "unknown request"
            conn.send(M.Ack(id=msg.id, op=op, ok=False, message=why))
            return
        if isinstance(msg, M.Cancel):
            conn.send(M.Ack(id=msg.id, op=op, ok=True))
            self._spawn(req.run.cancel())
            return
        ok = req.run.suspend() if isinstance(msg, M.Suspend) else req.run.resume()
        conn.send(
            M.Ack(
                id=msg.id,
                op=op,
                ok=ok,
                message=None if ok else f"action {req.action!r} cannot {op} (suspendable = false?)",
            )
        )

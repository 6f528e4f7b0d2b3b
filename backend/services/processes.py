"""The local processes ``rtm serve`` starts and stops with itself.

The file (``nets/examples/local.toml`` by default; format in docs/service.md)
lists processes -- the simulated robot's driver, the PN Task Servers -- and
the location map of the default nets. The :class:`Supervisor` starts them in
file order, each in its own process group, waits for its readiness line,
and never restarts one silently: a process that exits is shown as exited
(with its last output lines) in ``GET /api/servers``. On shutdown it sends
SIGTERM to every group it started, then SIGKILL after a grace period.

A ``kill -9`` of the service cannot run that shutdown, so (1) children get
SIGTERM from the kernel when the service dies (Linux ``PR_SET_PDEATHSIG``),
(2) the groups started are written to ``<data>/processes.json`` with their
leader's start time, the machine's boot id and the service's tag, and the
next start kills what survives: each whole group (also when its leader is
gone: a group id is not reused while a member lives) and every process
whose environment carries the tag (``RTM_SERVICE_TAG``, inherited by every
descendant, also those that left the group: a task server's actions),
(3) ports are picked free at each start and stale socket files named in
``stale`` are removed before a process starts.
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import logging
import os
import secrets
import signal
import socket
import subprocess
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, ClassVar

from pydantic import BaseModel, BeforeValidator, Field, PrivateAttr, field_validator

from backend.executor import LocationMap, ServerAddress
from backend.petri.errors import NetError
from backend.petri.tomlfile import TomlModel, read_toml, validate_toml
from backend.taskserver.warden import SERVICE_TAG_ENV as TAG_ENV

log = logging.getLogger("rtm.processes")

KINDS = ("robot", "task_server", "other")
PIDFILE = "processes.json"


def _strings(value: object) -> object:
    """A string or a list of strings, as a tuple."""
    if isinstance(value, str):
        return (value,)
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ValueError("must be a string or a list of strings")
    return tuple(value)


def _seconds(value: object) -> object:
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0 < value <= 600:
        raise ValueError("must be a number of seconds in (0, 600]")
    return float(value)


Strings = Annotated[tuple[str, ...], BeforeValidator(_strings)]
Seconds = Annotated[float, BeforeValidator(_seconds)]


class ProcessServer(TomlModel):
    """A task_server process's address, placeholders allowed."""

    url: str = Field(description="websocket URL, e.g. ws://127.0.0.1:{port}")
    token: str = Field(default="{token}", description="its shared token")


class ProcessSpec(TomlModel):
    """One ``[[process]]`` of the file."""

    name: str = Field(description="unique; a task_server's name is its server name")
    kind: str = Field(default="other", description=f"one of {', '.join(KINDS)}")
    argv: Strings = Field(description="the command as an argument list, never a shell line")
    env: dict[str, str] = Field(default_factory=dict)
    cwd: str = "{root}"
    ready: str | None = Field(default=None, description="readiness line in its output")
    ready_timeout_s: Seconds = 30.0
    requires: Strings = Field(default=(), description="files that must exist, else skipped")
    after: Strings = Field(default=(), description="processes listed before it to wait for")
    stale: Strings = Field(default=(), description="socket files removed before it starts")
    server: ProcessServer | None = None
    stop_timeout_s: Seconds = 5.0

    @field_validator("name", mode="before")
    @classmethod
    def _named(cls, name: object) -> object:
        if not isinstance(name, str) or not name:
            raise ValueError("a non-empty name is required")
        return name

    @field_validator("kind")
    @classmethod
    def _kind(cls, kind: str) -> str:
        if kind not in KINDS:
            raise ValueError(f"must be one of {', '.join(KINDS)}")
        return kind

    @field_validator("argv")
    @classmethod
    def _argv(cls, argv: tuple[str, ...]) -> tuple[str, ...]:
        if not argv:
            raise ValueError("must not be empty")
        return argv

    @field_validator("ready")
    @classmethod
    def _ready(cls, ready: str | None) -> str | None:
        if ready is not None and not ready:
            raise ValueError("must be a non-empty string")
        return ready


class LocalConfig(TomlModel):
    """A whole local-process file: ``[[process]]`` entries and ``[actions]``."""

    sections: ClassVar[str] = "[[process]], [actions]"

    processes: tuple[ProcessSpec, ...] = Field(default=(), alias="process")
    actions: dict[str, str] = Field(
        default_factory=dict, description="action name -> task_server process"
    )
    _source: str = PrivateAttr(default="local.toml")

    @property
    def source(self) -> str:
        """The file it was read from (its folder is ``{config_dir}``)."""
        return self._source


def parse_local(data: object, source: str = "local.toml") -> LocalConfig:
    """Validate a parsed local-process file (the table ``tomllib`` read);
    NetError names the element.

    Beyond each entry's own checks (the models above): names are unique,
    ``after`` names a process listed before, only a task_server has (and
    needs) a ``server``, and ``[actions]`` names task_server processes.
    """
    config = validate_toml(LocalConfig, data, source)
    config._source = source
    names: set[str] = set()
    for spec in config.processes:
        where = f"{source}: process[{spec.name}]"
        if spec.name in names:
            raise NetError(where, "two processes have this name")
        for dep in spec.after:
            if dep not in names:
                raise NetError(f"{where}.after", f"{dep!r} is not a process listed before it")
        names.add(spec.name)
        if spec.server is not None and spec.kind != "task_server":
            raise NetError(f"{where}.server", "only a task_server has a server address")
        if spec.server is None and spec.kind == "task_server":
            raise NetError(f"{where}.server", "a task_server needs server = {url, token}")
    servers = {s.name for s in config.processes if s.kind == "task_server"}
    for key, server in config.actions.items():
        if server not in servers:
            raise NetError(f"{source}: actions.{key}", f"{server!r} is not a task_server process")
    return config


def load_local(path: str | Path) -> LocalConfig:
    """Read and validate a local-process file; NetError names the element."""
    return parse_local(read_toml(path, "the local process file"), str(path))


def free_port(host: str = "127.0.0.1") -> int:
    """A port nobody listens on right now (the kernel's choice)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def boot_id() -> str:
    """This boot of the machine (pids and start times are per boot)."""
    try:
        return Path("/proc/sys/kernel/random/boot_id").read_text(encoding="ascii").strip()
    except OSError:
        return ""


def _stat(pid: int) -> tuple[str, int, int] | None:
    """(state, pgid, start time in clock ticks since boot) from /proc/PID/stat."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            fields = fh.read().rsplit(b")", 1)[1].split()
    except OSError:
        return None
    # fields[0] is field 3 of proc(5): state; pgid is field 5, starttime 22
    return fields[0].decode(), int(fields[2]), int(fields[19])


def start_ticks(pid: int) -> int | None:
    st = _stat(pid)
    return None if st is None else st[2]


def _pids() -> list[int]:
    return [int(d) for d in os.listdir("/proc") if d.isdigit()]


def _tagged(value: str) -> list[int]:
    """Processes of this user whose environment has RTM_SERVICE_TAG=value."""
    needle = f"{TAG_ENV}={value}".encode()
    found = []
    for pid in _pids():
        try:
            with open(f"/proc/{pid}/environ", "rb") as fh:
                if needle in fh.read().split(b"\0"):
                    found.append(pid)
        except OSError:
            continue
    return found


def _group_is_ours(pgid: int, started: int) -> bool:
    """A group whose leader is gone is still the one started when a live
    member is not older than the recorded leader (ids are not reused while
    a member lives)."""
    for pid in _pids():
        st = _stat(pid)
        if st is not None and st[1] == pgid and st[0] != "Z" and st[2] >= started:
            return True
    return False


def _die_with_parent() -> None:  # pragma: no cover - runs in the child
    # PR_SET_PDEATHSIG = 1: SIGTERM when the parent dies, also by kill -9.
    with contextlib.suppress(Exception):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM, 0, 0, 0)


class ProcessView(BaseModel):
    """A local process of the service's local-process file."""

    name: str
    kind: str
    state: str = Field(description="pending|skipped|starting|running|failed|exited|stopped")
    message: str = ""
    pid: int | None = None
    url: str | None = None
    started_at: float | None = None
    exit_code: int | None = None
    output_tail: list[str] = Field(default_factory=list)
    restarts: int = Field(default=0, description="the supervisor never restarts a process")


@dataclass
class Child:
    """A started (or skipped) local process and what is known about it."""

    spec: ProcessSpec
    state: str = "pending"  # pending|skipped|starting|running|failed|exited|stopped
    message: str = ""
    pid: int | None = None
    port: int | None = None
    url: str | None = None
    token: str | None = None
    started_at: float | None = None
    start_ticks: int | None = None  # the leader's start time (/proc), for reuse checks
    exit_code: int | None = None
    tail: deque[str] = field(default_factory=lambda: deque(maxlen=40))
    proc: subprocess.Popen[str] | None = None
    ready: threading.Event = field(default_factory=threading.Event)

    def public(self) -> ProcessView:
        return ProcessView(
            name=self.spec.name,
            kind=self.spec.kind,
            state=self.state,
            message=self.message,
            pid=self.pid,
            url=self.url,
            started_at=self.started_at,
            exit_code=self.exit_code,
            output_tail=list(self.tail)[-10:],
        )


class Supervisor:
    """Starts, watches and stops the local processes of one service.

    Args:
        config: the parsed local-process file.
        data: the service's data directory ({data}; the pid file lives there).
        root: the repository root ({root}).
        viser_port: {viser_port}.
        start_robot: start processes of kind ``robot``.
        start_task_servers: start processes of kind ``task_server``.
    """

    def __init__(
        self,
        config: LocalConfig,
        data: Path,
        root: Path,
        viser_port: int = 8080,
        start_robot: bool = True,
        start_task_servers: bool = True,
    ) -> None:
        self.config = config
        self.data = Path(data)
        self.root = Path(root)
        self.viser_port = viser_port
        self.start_robot = start_robot
        self.start_task_servers = start_task_servers
        self.children: dict[str, Child] = {s.name: Child(s) for s in config.processes}
        self._viser_checked = False
        self._lock = threading.Lock()
        self._stopping = False
        # Inherited by every descendant: how the next start finds leftovers
        # that left their process group.
        self.tag = secrets.token_hex(12)

    # -------------------------------------------------------------- start
    def _viser(self) -> int:
        """The configured viser port, or a free one when it is taken (another
        service on this machine) -- logged, and visible in the driver's output."""
        if not self._viser_checked:
            self._viser_checked = True
            with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
                try:
                    s.bind(("127.0.0.1", self.viser_port))
                except OSError:
                    taken = self.viser_port
                    self.viser_port = free_port()
                    log.warning("viser port %d is taken; using %d", taken, self.viser_port)
        return self.viser_port

    def _subst(self, text: str, child: Child) -> str:
        values = {
            "python": sys.executable,
            "root": str(self.root),
            "data": str(self.data.resolve()),
            "config_dir": str(Path(self.config.source).resolve().parent),
            "viser_port": str(self._viser()) if "{viser_port}" in text else "",
            "port": str(child.port or ""),
            "token": child.token or "",
        }
        out = text
        for k, v in values.items():
            out = out.replace("{" + k + "}", v)
        return out

    def kill_stale(self) -> list[int]:
        """Kill what a previous, killed service left behind; the pids and
        group ids signalled.

        Each recorded group is killed whole when it is still the one that
        was started (same boot; the leader alive with its recorded start
        time, or gone with a member no older than it); then every process
        carrying a recorded tag. Entries without a start time (older pid
        files) are trusted only when the leader's command line matches.
        """
        path = self.data / PIDFILE
        killed: list[int] = []
        try:
            entries = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return killed
        boot = boot_id()
        tags: set[str] = set()
        for entry in entries.values() if isinstance(entries, dict) else []:
            if not isinstance(entry, dict):
                continue
            pgid = entry.get("pgid")
            if not isinstance(pgid, int) or isinstance(pgid, bool) or pgid <= 1:
                continue
            started = entry.get("start_ticks")
            if isinstance(started, int) and entry.get("boot_id") == boot:
                tag = entry.get("tag")
                if isinstance(tag, str) and tag:
                    tags.add(tag)
                leader = start_ticks(pgid)
                ours = leader == started if leader is not None else _group_is_ours(pgid, started)
            elif "start_ticks" not in entry:
                ours = self._cmdline(pgid) == entry.get("cmdline", "")
            else:
                continue  # another boot: nothing of it is alive
            if ours:
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.killpg(pgid, signal.SIGKILL)
                    killed.append(pgid)
        for tag in sorted(tags):
            for pid in _tagged(tag):
                if pid == os.getpid():
                    continue
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)
        with contextlib.suppress(OSError):
            path.unlink()
        if killed:
            log.warning("killed stale local processes and groups %s", killed)
        return killed

    @staticmethod
    def _cmdline(pid: int) -> str | None:
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as fh:
                return fh.read().replace(b"\0", b" ").decode(errors="replace").strip()
        except OSError:
            return None

    def _write_pidfile(self) -> None:
        entries = {}
        boot = boot_id()
        for name, c in self.children.items():
            if c.proc is not None and c.state in ("starting", "running"):
                entries[name] = {
                    "pgid": c.pid,
                    "cmdline": " ".join(c.proc.args),  # type: ignore[arg-type]
                    "start_ticks": c.start_ticks,
                    "boot_id": boot,
                    "tag": self.tag,
                }
        path = self.data / PIDFILE
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(entries), encoding="utf-8")
        os.replace(tmp, path)

    def start(self) -> None:
        """Start every process in file order; blocks until each is ready,
        failed or timed out (a failure is reported, never fatal). Processes
        start concurrently, except that one waits for the readiness of the
        processes named in its ``after``.

        Call it from the thread that lives as long as the service (the main
        thread): the kernel's parent-death signal follows the creating
        thread, so children started from a short-lived thread would die
        with it.
        """
        self.data.mkdir(parents=True, exist_ok=True)
        self.kill_stale()
        launched: list[Child] = []
        for spec in self.config.processes:
            child = self.children[spec.name]
            if self._stopping:
                break
            if spec.kind == "robot" and not self.start_robot:
                child.state, child.message = "skipped", "not started (--no-robot)"
                continue
            if spec.kind == "task_server" and not self.start_task_servers:
                child.state, child.message = "skipped", "not started (--no-task-servers)"
                continue
            needed = [self._subst(r, child) for r in spec.requires]
            missing = [r for r in needed if not Path(r).exists()]
            if missing:
                child.state, child.message = "skipped", f"not started: {missing[0]} is missing"
                log.warning("%s: %s", spec.name, child.message)
                continue
            for dep in spec.after:
                self._await_ready(self.children[dep])
            down = [d for d in spec.after if self.children[d].state != "running"]
            if down:
                child.state = "skipped"
                child.message = f"not started: {down[0]} is not running"
                log.warning("%s: %s", spec.name, child.message)
                continue
            if self._launch(child):
                launched.append(child)
        for child in launched:
            self._await_ready(child)
        self._write_pidfile()

    def _launch(self, child: Child) -> bool:
        spec = child.spec
        child.port = free_port()
        child.token = secrets.token_urlsafe(24)
        for pattern in spec.stale:
            stale = Path(self._subst(pattern, child))
            if stale.exists() and not stale.is_dir():
                stale.unlink()
        argv = [self._subst(a, child) for a in spec.argv]
        env = {**os.environ, **{k: self._subst(v, child) for k, v in spec.env.items()}}
        env["PYTHONUNBUFFERED"] = "1"
        env[TAG_ENV] = self.tag
        if spec.server:
            child.url = self._subst(spec.server.url, child)
        try:
            proc = subprocess.Popen(
                argv,
                cwd=self._subst(spec.cwd, child),
                env=env,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                text=True,
                bufsize=1,
                start_new_session=True,  # its own process group, killed as one
                preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None,
            )
        except OSError as err:
            child.state, child.message = "failed", f"cannot start: {err}"
            log.error("%s: %s", spec.name, child.message)
            return False
        child.proc, child.pid = proc, proc.pid
        child.start_ticks = start_ticks(proc.pid)
        child.state, child.started_at = "starting", time.time()
        self._write_pidfile()
        threading.Thread(target=self._read, args=(child,), daemon=True).start()
        return True

    def _await_ready(self, child: Child) -> None:
        spec = child.spec
        if child.state != "starting" or child.proc is None:
            return
        if spec.ready:
            left = spec.ready_timeout_s - (time.time() - (child.started_at or time.time()))
            ok = child.ready.wait(max(0.0, left))
        else:
            ok = True
        if child.state == "starting":
            if ok:
                child.state, child.message = "running", "ready"
                log.info("%s ready (pid %d)", spec.name, child.proc.pid)
            else:
                child.state = "failed"
                child.message = f"no readiness line {spec.ready!r} in {spec.ready_timeout_s:g} s"
                log.error("%s: %s", spec.name, child.message)
                self._kill(child)

    def _read(self, child: Child) -> None:
        proc = child.proc
        assert proc is not None and proc.stdout is not None
        for line in proc.stdout:
            line = line.rstrip("\n")
            child.tail.append(line)
            if child.spec.ready and child.spec.ready in line:
                child.ready.set()
        proc.stdout.close()
        code = proc.wait()
        child.exit_code = code
        if child.state in ("starting", "running"):
            if self._stopping:
                child.state = "stopped"
            else:
                was = child.state
                child.state = "exited" if was == "running" else "failed"
                child.message = f"exited with code {code}" + (
                    f": {child.tail[-1]}" if child.tail else ""
                )
                log.error("%s %s (not restarted)", child.spec.name, child.message)
        child.ready.set()

    # --------------------------------------------------------------- stop
    def _kill(self, child: Child) -> None:
        proc = child.proc
        if proc is None or proc.poll() is not None:
            return
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(child.spec.stop_timeout_s)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)
        # the group may still hold grandchildren (a task server's actions)
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)

    def stop(self) -> None:
        """SIGTERM every started group in reverse order, SIGKILL after the grace."""
        self._stopping = True
        for child in reversed(list(self.children.values())):
            if child.proc is not None:
                self._kill(child)
                if child.state in ("starting", "running"):
                    child.state = "stopped"
        # Descendants that left their group (their own session) carry the tag.
        for pid in _tagged(self.tag):
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(pid, signal.SIGKILL)
        with contextlib.suppress(OSError):
            (self.data / PIDFILE).unlink()

    # ------------------------------------------------------------ queries
    def location_map(self) -> LocationMap:
        """Servers of the running task-server processes and the [actions] map."""
        servers = {
            c.spec.name: ServerAddress(
                c.spec.name, c.url or "", self._subst(c.spec.server.token, c)
            )
            for c in self.children.values()
            if c.spec.kind == "task_server" and c.spec.server and c.state == "running"
        }
        actions = {k: v for k, v in self.config.actions.items() if v in servers}
        return LocationMap(servers, actions)

    def public(self) -> list[ProcessView]:
        return [c.public() for c in self.children.values()]

    def viser_url(self) -> str | None:
        """Address of the 3D scene when a running robot process serves one."""
        for child in self.children.values():
            if (
                child.spec.kind == "robot"
                and child.state == "running"
                and any("{viser_port}" in a for a in child.spec.argv)
            ):
                return f"http://127.0.0.1:{self.viser_port}/"
        return None


def merge_locations(local: LocationMap, configured: LocationMap | None) -> LocationMap:
    """The configured location file wins over the local processes' map."""
    if configured is None:
        return local
    return LocationMap(
        {**local.servers, **configured.servers}, {**local.actions, **configured.actions}
    )


__all__ = [
    "Child",
    "LocalConfig",
    "ProcessSpec",
    "Supervisor",
    "free_port",
    "load_local",
    "merge_locations",
    "parse_local",
]

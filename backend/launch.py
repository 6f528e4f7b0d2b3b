"""Start rtm's own processes as subprocesses and wait until they answer.

One place for what the tests, the benchmarks (``bench/``) and the example
scripts (``examples/``) all do: pick a free port, start ``rtm serve``,
``rtm task-server`` or the simulated Puma driver (``python -m
robot_sim.driver``), wait until it answers, and stop it and every process it
started.

* Commands are argument lists run without a shell (``sys.executable -m
  backend.cli ...``), in a session of their own (``start_new_session``), so
  that the process group can be killed whole at the end.
* Every wait has a deadline and ends early when the process exits. Readiness
  is an event, not a poll: a reader thread drains the process's output (so a
  chatty child never blocks on a full pipe), keeps it for error messages and
  an optional log file, and wakes waiters on each line. ``rtm serve`` prints
  ``listening on`` once its socket is bound; one ``GET /api/health`` then
  waits in the socket's backlog until the application has started.
* :meth:`Launched.stop` is the clean stop: SIGTERM to the process, a bounded
  wait, then SIGKILL to whatever is left of its process group (the Puma
  driver or task servers ``rtm serve`` started, actions a task server ran).

This module imports nothing of rtm (tests/test_architecture.py keeps it so):
it talks to the processes only through their command lines, their output
and HTTP, exactly as a user would.

Typical use::

    with launch.serve(tmp / "data", args=["--no-robot"]) as svc:
        httpx.get(svc.url + "/api/health")
"""

from __future__ import annotations

import atexit
import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import IO, Self, TypeVar

ROOT = Path(__file__).resolve().parents[1]
"""The repository (the working directory of every process started here)."""

T = TypeVar("T")


class LaunchError(RuntimeError):
    """A process did not get ready in time, or exited first; the message
    ends with the tail of its output."""


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port nobody listens on right now (the kernel's choice of an
    ephemeral port; another process may take it before it is used, so prefer
    ``--port 0`` where a command prints the port it got)."""
    with socket.socket() as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def socket_path(prefix: str = "rtm-puma-") -> str:
    """A fresh path for a Unix socket in a new folder under /tmp (a socket
    path must stay under 108 bytes, which pytest's tmp_path may exceed)."""
    return os.path.join(tempfile.mkdtemp(prefix=prefix, dir="/tmp"), "d.sock")


def wait_until(
    predicate: Callable[[], T | None],
    timeout_s: float = 20.0,
    what: str = "the condition",
    *,
    interval_s: float = 0.02,
) -> T:
    """The first truthy value of ``predicate()``, tried every ``interval_s``
    until ``timeout_s`` have passed; then :class:`LaunchError` naming ``what``.

    For conditions that only an outside state shows (a run's state over
    HTTP, a file appearing); an event the caller can await is better.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() >= deadline:
            raise LaunchError(f"timed out after {timeout_s:g} s waiting for {what}")
        time.sleep(interval_s)


_LIVE: set[Launched] = set()
_OWNER = os.getpid()


@atexit.register
def _stop_leftovers() -> None:
    """A process whose owner forgot to stop it does not outlive the owner
    (only in the process that started it: a forked child leaves it be)."""
    if os.getpid() == _OWNER:
        for p in list(_LIVE):
            p.stop(timeout_s=5)


class Launched:
    """One started subprocess, its output and its clean stop.

    Use as a context manager, or call :meth:`stop` (idempotent).
    """

    TAIL = 4000
    """How many of the last output lines are kept in memory."""

    def __init__(
        self,
        argv: Sequence[str],
        *,
        name: str | None = None,
        env: Mapping[str, str] | None = None,
        log: Path | None = None,
        cwd: Path = ROOT,
    ) -> None:
        """Start ``argv`` (a list, never a shell line) in its own session.

        Args:
            argv: the command; ``argv[0]`` is usually ``sys.executable``.
            name: what error messages call it (default: ``argv[2:4]`` joined).
            env: the environment; default this process's.
            log: a file that gets every output line too (appended).
            cwd: the working directory, the repository by default.
        """
        self.argv = [str(a) for a in argv]
        self.name = name or " ".join(self.argv[2:4]) or self.argv[0]
        self.log = log
        self.lines: list[str] = []
        """The output so far (the last :attr:`TAIL` to ``2 * TAIL`` lines)."""
        self._dropped = 0  # lines dropped from the front of ``lines``
        self._seen = threading.Condition()
        self._eof = False
        self.proc = subprocess.Popen(
            self.argv,
            cwd=cwd,
            env=dict(env) if env is not None else None,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        _LIVE.add(self)
        self._reader = threading.Thread(
            target=self._drain, name=f"output of {self.name}", daemon=True
        )
        self._reader.start()

    @property
    def pid(self) -> int:
        return self.proc.pid

    @property
    def returncode(self) -> int | None:
        return self.proc.poll()

    def alive(self) -> bool:
        return self.proc.poll() is None

    def _drain(self) -> None:
        out = self.proc.stdout
        assert out is not None
        sink: IO[str] | None = None
        if self.log is not None:
            self.log.parent.mkdir(parents=True, exist_ok=True)
            sink = self.log.open("a", encoding="utf-8")
        try:
            for raw in iter(out.readline, b""):
                line = raw.decode("utf-8", "replace").rstrip("\n")
                if sink is not None:
                    sink.write(line + "\n")
                    sink.flush()
                with self._seen:
                    self.lines.append(line)
                    if len(self.lines) > 2 * self.TAIL:
                        del self.lines[: self.TAIL]
                        self._dropped += self.TAIL
                    self._seen.notify_all()
        except (OSError, ValueError):
            pass  # the pipe was closed under us: the output ends here
        finally:
            if sink is not None:
                sink.close()
            with self._seen:
                self._eof = True
                self._seen.notify_all()

    def output(self, last: int = 40) -> str:
        """The last ``last`` lines of output (stdout and stderr together)."""
        with self._seen:
            return "\n".join(self.lines[-last:])

    def fail(self, why: str) -> LaunchError:
        """An error naming the process, ``why``, and its last output."""
        if self._eof:  # output closed: the exit code follows in a moment
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.proc.wait(2)
        code = self.proc.poll()
        state = "running" if code is None else f"exit code {code}"
        return LaunchError(f"{self.name}: {why} ({state}); its output:\n{self.output()}")

    def wait_line(
        self, needle: str | Callable[[str], bool], timeout_s: float, *, start: int = 0
    ) -> str:
        """The first output line from index ``start`` on that contains
        ``needle`` (or for which ``needle(line)`` is true); waits for it until
        ``timeout_s`` (then :class:`LaunchError`), or fails at once when the
        output ends first."""
        found = needle if callable(needle) else lambda line: needle in line
        deadline = time.monotonic() + timeout_s
        i = start  # counted from the first line ever, across dropped ones
        with self._seen:
            while True:
                i = max(i, self._dropped)
                while i - self._dropped < len(self.lines):
                    line = self.lines[i - self._dropped]
                    if found(line):
                        return line
                    i += 1
                left = deadline - time.monotonic()
                if self._eof:
                    raise self.fail(f"output ended before a line with {needle!r}")
                if left <= 0:
                    raise self.fail(f"no line with {needle!r} in {timeout_s:g} s")
                self._seen.wait(left)

    def wait_exit(self, timeout_s: float) -> int:
        """The exit code once the process has ended (LaunchError after ``timeout_s``)."""
        try:
            return self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            raise self.fail(f"still running after {timeout_s:g} s") from None

    def send(self, sig: int) -> None:
        """Send ``sig`` to the process itself (not its group)."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)

    def kill_group(self) -> None:
        """SIGKILL to every process left in the group (none is fine)."""
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.proc.pid, signal.SIGKILL)

    def stop(self, timeout_s: float = 30.0) -> int | None:
        """The clean stop: SIGTERM, up to ``timeout_s`` for the process to
        end, then SIGKILL to its whole group; returns the exit code (None if
        it had to be killed and still has not been reaped)."""
        if self.proc.poll() is None:
            self.proc.terminate()
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.proc.wait(timeout_s)
        self.kill_group()
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.proc.wait(10)
        # A grandchild in another group may still hold the pipe: then the
        # daemon reader ends with it, and the pipe is not closed under it.
        self._reader.join(5)
        if self.proc.stdout is not None and not self._reader.is_alive():
            self.proc.stdout.close()
        _LIVE.discard(self)
        return self.proc.returncode

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def rtm(*args: str) -> list[str]:
    """The argv of ``rtm ARGS`` with this interpreter (no installed script needed)."""
    return [sys.executable, "-m", "backend.cli", *args]


class Service(Launched):
    """``rtm serve`` on 127.0.0.1 (started by :func:`serve`), ready once
    ``GET /api/health`` says ok."""

    data: Path
    """The service's data directory."""
    port: int
    url: str
    """``http://127.0.0.1:PORT``."""
    token: str | None
    """The API token the health check sends, if the service needs one."""

    def health(self, timeout_s: float = 2.0) -> dict[str, object] | None:
        """The body of ``GET /api/health``, or None while it does not answer."""
        req = urllib.request.Request(self.url + "/api/health")
        if self.token:
            req.add_header("Authorization", f"Bearer {self.token}")
        try:
            with urllib.request.urlopen(req, timeout=timeout_s) as r:
                return json.load(r)
        except (urllib.error.URLError, OSError, ValueError):
            return None

    def wait_ready(self, timeout_s: float) -> Self:
        """Wait for the bound socket (its ``listening on`` line), then for
        the application to answer ``/api/health`` with status ok."""
        deadline = time.monotonic() + timeout_s
        self.wait_line("rtm serve: listening on", timeout_s)
        while self.alive():
            left = deadline - time.monotonic()
            if left <= 0:
                break
            # The request waits in the listen backlog until uvicorn serves.
            body = self.health(timeout_s=min(left, 10.0))
            if body is not None and body.get("status") == "ok":
                return self
            with self._seen:  # a refused or early-closed request: wait a moment or for the exit
                self._seen.wait(min(0.1, max(left, 0)))
        raise self.fail(f"/api/health did not answer ok in {timeout_s:g} s")


def serve(
    data: Path,
    *,
    port: int | None = None,
    args: Sequence[str] = (),
    env: Mapping[str, str] | None = None,
    log: Path | None = None,
    token: str | None = None,
    timeout_s: float = 90.0,
) -> Service:
    """``rtm serve --port PORT --data DATA ARGS``, ready (stopped again if it is not).

    Args:
        data: the data directory.
        port: the port, a free one by default.
        args: further ``rtm serve`` options (``--no-robot``, ``--local F``, ...).
        env: the environment (e.g. ``RTM_WS_HEARTBEAT_S``); default this process's.
        log: a file that gets the service's output.
        token: the API token the health check sends, if the service needs one.
        timeout_s: how long it may take to answer.
    """
    port = port or free_port()
    argv = rtm("serve", "--port", str(port), "--data", str(data), *args)
    svc = Service(argv, name=f"rtm serve :{port}", env=env, log=log)
    svc.data, svc.port, svc.url, svc.token = Path(data), port, f"http://127.0.0.1:{port}", token
    return _ready(svc, lambda: svc.wait_ready(timeout_s))


class TaskServer(Launched):
    """``rtm task-server``; ready once it prints ``listening on``."""

    url: str
    """What follows ``listening on``: ``ws://127.0.0.1:PORT`` or the Zenoh locator and key."""
    port: int | None
    """The TCP port of that address, when it names one."""

    def wait_ready(self, timeout_s: float) -> Self:
        line = self.wait_line(" listening on ", timeout_s)
        self.url = line.split(" listening on ", 1)[1].strip()
        try:
            self.port = int(self.url.rsplit(":", 1)[1].split()[0])
        except (IndexError, ValueError):
            self.port = None
        return self


def task_server(
    config: Path,
    *,
    port: int = 0,
    args: Sequence[str] | None = None,
    env: Mapping[str, str] | None = None,
    log: Path | None = None,
    timeout_s: float = 60.0,
) -> TaskServer:
    """``rtm task-server --config CONFIG --port PORT``, ready; ``args``, when
    given, replace ``--port PORT`` (e.g. the Zenoh options). Port 0 lets the
    kernel choose; the server's :attr:`TaskServer.url` says which."""
    rest = ["--port", str(port)] if args is None else list(args)
    ts = TaskServer(
        rtm("task-server", "--config", str(config), *rest),
        name=f"rtm task-server {Path(config).stem}",
        env=env,
        log=log,
    )
    return _ready(ts, lambda: ts.wait_ready(timeout_s))


class PumaDriver(Launched):
    """The simulated Puma driver (``python -m robot_sim.driver``) on a Unix socket."""

    socket: str
    """The driver's socket path (``RTM_PUMA_SOCKET`` of its clients)."""


def puma_driver(
    socket_file: str | None = None,
    *,
    seed: int | None = 1,
    realtime_factor: float | None = 0.0,
    viewer: bool = False,
    args: Sequence[str] = (),
    env: Mapping[str, str] | None = None,
    log: Path | None = None,
    timeout_s: float = 90.0,
) -> PumaDriver:
    """The Puma driver, ready (it prints ``ready`` once it accepts connections).

    Args:
        socket_file: its socket; a fresh short path by default.
        seed: the work cell's seed (``--seed``); None leaves it to the
            driver (``RTM_PUMA_SEED`` in its environment).
        realtime_factor: 0 steps as fast as it goes, 1 in real time; None
            leaves it to the driver (``RTM_PUMA_REALTIME_FACTOR``).
        viewer: start the viser scene too (off: ``--no-viewer``).
        args: further driver options (later ones win over the above).
        env: the environment; default this process's.
        log: a file that gets the driver's output.
        timeout_s: how long it may take to get ready.
    """
    path = socket_file or socket_path()
    argv = [sys.executable, "-m", "robot_sim.driver", "--socket", path]
    argv += [] if viewer else ["--no-viewer"]
    argv += [] if realtime_factor is None else ["--realtime-factor", f"{realtime_factor:g}"]
    argv += [*([] if seed is None else ["--seed", str(seed)]), *args]
    drv = PumaDriver(argv, name="puma driver", env=env, log=log)
    drv.socket = path
    return _ready(drv, lambda: drv.wait_line("ready", timeout_s))


L = TypeVar("L", bound=Launched)


def _ready(proc: L, wait: Callable[[], object]) -> L:
    """``proc`` once ``wait()`` returned; stopped (and the error raised) when it failed."""
    try:
        wait()
    except BaseException:
        proc.stop(timeout_s=5)
        raise
    return proc

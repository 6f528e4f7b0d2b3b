"""Real ``rtm task-server`` processes on loopback for the tests.

Each server is started with ``python -m backend.cli task-server --port 0``;
the fixture waits for its "listening on ws://..." line and kills every
process it started at teardown (SIGKILL).
"""

from __future__ import annotations

import os
import selectors
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[2]
ACT = str(REPO / "nets" / "examples" / "exec" / "actions" / "act.py")
TOKEN = "test-token-0123456789"


def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f'"{k}" = {toml_value(x)}' for k, x in v.items()) + "}"
    raise TypeError(v)


def write_config(
    path: Path,
    name: str,
    actions: list[dict[str, Any]],
    *,
    token: str | None = TOKEN,
    heartbeat_s: float = 0.2,
    missed: int = 5,
) -> Path:
    lines = ["[server]", f"name = {toml_value(name)}"]
    if token is not None:
        lines.append(f"token = {toml_value(token)}")
    lines += [f"heartbeat_s = {heartbeat_s}", f"dead_after_missed = {missed}", ""]
    for action in actions:
        lines.append("[[action]]")
        lines += [f"{k} = {toml_value(v)}" for k, v in action.items()]
        lines.append("")
    path.write_text("\n".join(lines), encoding="utf-8")
    return path


def act(*args: str) -> list[str]:
    return ["{python}", ACT, *args]


@dataclass
class ServerProc:
    name: str
    proc: subprocess.Popen[str]
    url: str
    port: int
    config: Path
    args: tuple[str, ...] | None = None

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(10)

    def freeze(self) -> None:
        os.kill(self.proc.pid, signal.SIGSTOP)

    def thaw(self) -> None:
        os.kill(self.proc.pid, signal.SIGCONT)


def wait_listening(proc: subprocess.Popen[str], timeout_s: float = 30.0) -> tuple[str, list[str]]:
    assert proc.stdout is not None
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    lines: list[str] = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if not sel.select(timeout=0.2):
            if proc.poll() is not None:
                break
            continue
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line.rstrip("\n"))
        if " listening on " in line:
            return line.split(" listening on ")[1].strip(), lines
    proc.kill()
    raise AssertionError(f"task server did not start: {lines}")


class Servers:
    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.procs: list[ServerProc] = []

    def start(
        self, name: str, actions: list[dict[str, Any]], *, port: int = 0, **kw: Any
    ) -> ServerProc:
        cfg = write_config(self.tmp / f"{name}.toml", name, actions, **kw)
        return self.start_config(name, cfg, port=port)

    def start_config(
        self, name: str, cfg: Path, *, port: int = 0, args: tuple[str, ...] | None = None
    ) -> ServerProc:
        """Start ``rtm task-server``; ``args`` replaces ``--port`` (e.g. Zenoh's flags)."""
        err = open(self.tmp / f"{name}.{len(self.procs)}.err", "w")  # noqa: SIM115
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "backend.cli",
                "task-server",
                "--config",
                str(cfg),
                *(("--port", str(port)) if args is None else args),
            ],
            cwd=REPO,
            stdout=subprocess.PIPE,
            stderr=err,
            text=True,
        )
        err.close()
        url, _ = wait_listening(proc)
        sp = ServerProc(name, proc, url, int(url.rsplit(":", 1)[1].split()[0]), cfg, args)
        self.procs.append(sp)
        return sp

    def restart(self, server: ServerProc) -> ServerProc:
        server.kill()
        return self.start_config(server.name, server.config, port=server.port, args=server.args)

    def close(self) -> None:
        for sp in self.procs:
            if sp.proc.poll() is None:
                os.kill(sp.proc.pid, signal.SIGCONT)
                sp.kill()
            if sp.proc.stdout is not None:
                sp.proc.stdout.close()


@pytest.fixture
def servers(tmp_path: Path):
    s = Servers(tmp_path)
    yield s
    s.close()


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is dead for our purpose
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def wait_until(predicate, timeout_s: float = 20.0, what: str = "condition") -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture(scope="session")
def tools():
    from types import SimpleNamespace

    return SimpleNamespace(
        act=act,
        ACT=ACT,
        TOKEN=TOKEN,
        REPO=REPO,
        pid_alive=pid_alive,
        wait_until=wait_until,
        write_config=write_config,
    )


@pytest.fixture(scope="module")
def module_servers(tmp_path_factory):
    s = Servers(tmp_path_factory.mktemp("servers"))
    yield s
    s.close()

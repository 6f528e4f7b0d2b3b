"""The warden: kills a task server's actions when the server dies or freezes.

Fencing in the sense of distributed locks (Kleppmann, *Designing
Data-Intensive Applications*, ch. 8, "leases and fencing"): an action may
run only while its task server holds a lease, and the lease is renewed from
the server's event loop. The warden is a separate, single-threaded process
in its own session (so neither a signal to the server nor a kill of the
server's process group reaches it), started once per task server; the
server tells it over a pipe which process groups it started and renews the
lease. The warden kills every group it watches, and every process that
carries the server's tag in its environment (descendants that left their
group), when

* the pipe reaches end of file: the server is gone, even by ``kill -9``;
* the lease is not renewed in time: the server is frozen (``SIGSTOP``) or
  its event loop is stuck, so it can neither report nor cancel.

Killing is SIGTERM (and SIGCONT, since a stopped process cannot handle
SIGTERM) to each group, then SIGKILL after the largest kill grace of the
groups. So an action is gone at most ``lease_s + kill_grace_s`` after the
server's last renewal (docs/execution.md, "Fencing").

This file runs as a script (``python -I warden.py TAG``) and imports only the
standard library, so starting it costs one interpreter start, once.

Commands on the warden's stdin, one per line::

    lease SECONDS          # the lease now ends SECONDS from now
    watch PGID GRACE_S     # a process group the server started
    forget PGID            # that group's leader has ended and was reaped
"""

from __future__ import annotations

import contextlib
import os
import select
import signal
import subprocess
import sys
import time

TAG_ENV = "RTM_TASK_SERVER_TAG"
# Set by ``rtm serve`` on the processes it starts; kept in every action's
# environment so its next start finds what a killed service left behind.
SERVICE_TAG_ENV = "RTM_SERVICE_TAG"
POLL_S = 0.02


def _proc_ids() -> list[int]:
    return [int(d) for d in os.listdir("/proc") if d.isdigit()]


def _stat(pid: int) -> tuple[str, int] | None:
    """(state, pgid) of a process from /proc/PID/stat, or None when gone."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            fields = fh.read().rsplit(b")", 1)[1].split()
    except OSError:
        return None
    return fields[0].decode(), int(fields[2])


def tagged(var: str, value: str) -> list[int]:
    """Processes (of this user) whose initial environment has ``var=value``."""
    needle = f"{var}={value}".encode()
    found = []
    for pid in _proc_ids():
        try:
            with open(f"/proc/{pid}/environ", "rb") as fh:
                env = fh.read().split(b"\0")
        except OSError:
            continue
        if needle in env:
            found.append(pid)
    return found


def kill_tagged(var: str, value: str) -> list[int]:
    """SIGKILL every process (of this user) with ``var=value`` in its environment."""
    if not value:
        return []
    pids = tagged(var, value)
    _signal(set(), set(pids), signal.SIGKILL)
    return pids


def _alive(groups: set[int], pids: set[int]) -> bool:
    """True while a member of the groups, or one of the pids, is not a zombie."""
    for pid in _proc_ids():
        st = _stat(pid)
        if st is not None and st[0] != "Z" and (pid in pids or st[1] in groups):
            return True
    return False


def _signal(groups: set[int], pids: set[int], sig: int) -> None:
    for pgid in groups:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(pgid, sig)
    for pid in pids:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.kill(pid, sig)


def fence(groups: dict[int, float], tag: str, why: str) -> None:
    """SIGTERM every watched group and tagged process, SIGKILL after the grace."""
    pids = set(tagged(TAG_ENV, tag)) if tag else set()
    if not groups and not pids:
        return
    pgids = set(groups)
    print(
        f"warden: {why}: killing process groups {sorted(pgids)} and processes {sorted(pids)}",
        file=sys.stderr,
        flush=True,
    )
    _signal(pgids, pids, signal.SIGTERM)
    _signal(pgids, pids, signal.SIGCONT)
    end = time.monotonic() + max(groups.values(), default=0.0)
    while time.monotonic() < end and _alive(pgids, pids):
        time.sleep(POLL_S)
    pids |= set(tagged(TAG_ENV, tag)) if tag else set()
    _signal(pgids, pids, signal.SIGKILL)


def main(argv: list[str]) -> int:
    tag = argv[1] if len(argv) > 1 else ""
    fd = sys.stdin.fileno()
    groups: dict[int, float] = {}
    deadline: float | None = None  # no lease before the first renewal
    pending = b""
    while True:
        timeout = None if deadline is None else max(0.0, deadline - time.monotonic())
        ready, _, _ = select.select([fd], [], [], timeout)
        if not ready:
            fence(groups, tag, "lease not renewed (task server frozen or stuck)")
            groups.clear()
            deadline = None
            continue
        chunk = os.read(fd, 65536)
        if not chunk:
            fence(groups, tag, "task server gone")
            return 0
        *lines, pending = (pending + chunk).split(b"\n")
        for line in lines:
            words = line.decode(errors="replace").split()
            if not words:
                continue
            word, *args = words
            if word == "lease":
                deadline = time.monotonic() + float(args[0])
            elif word == "watch":
                groups[int(args[0])] = float(args[1])
            elif word == "forget":
                groups.pop(int(args[0]), None)


class Warden:
    """The server's side: starts the warden process and talks to it.

    Writes go to a pipe the warden drains at once; a write that fails (the
    warden is gone) is ignored, since the warden is a second line of defence
    behind the server's own cancels and timeouts.
    """

    def __init__(self, tag: str) -> None:
        self.tag = tag
        self.proc = subprocess.Popen(
            [sys.executable, "-I", os.path.abspath(__file__), tag],
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            start_new_session=True,  # out of reach of the server's group kill
            close_fds=True,
        )
        assert self.proc.stdin is not None
        self._fd = self.proc.stdin.fileno()
        # Never block the server's event loop on a warden that stopped reading.
        os.set_blocking(self._fd, False)

    def _send(self, line: str) -> None:
        with contextlib.suppress(OSError):
            os.write(self._fd, line.encode() + b"\n")

    def renew(self, lease_s: float) -> None:
        self._send(f"lease {lease_s!r}")

    def watch(self, pgid: int, grace_s: float) -> None:
        self._send(f"watch {pgid} {grace_s!r}")

    def forget(self, pgid: int) -> None:
        self._send(f"forget {pgid}")

    def close(self) -> None:
        """End the warden (it kills what is still watched, then exits)."""
        assert self.proc.stdin is not None
        with contextlib.suppress(OSError):
            self.proc.stdin.close()
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.proc.wait(30)


if __name__ == "__main__":
    sys.exit(main(sys.argv))

"""A stand-in primitive action for examples and tests (run with {python}).

It reports events and its status as JSON lines on stdout (the protocol the
task server's Wait Execution watches), optionally sleeps, hangs, spawns a
child, or logs each execution to a file so tests can count executions.

    python act.py --events object_seen --status success --exit 0 --sleep 0.1
    python act.py --status-seq error,success --state /tmp/n   # k-th run: k-th status
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time


def say(obj: dict) -> None:
    sys.stdout.write(json.dumps(obj) + "\n")
    sys.stdout.flush()


def started_pids(log: str) -> list[int]:
    try:
        with open(log, encoding="utf-8") as f:
            return [int(ln.split()[2]) for ln in f if ln.split()[1:2] == ["start"]]
    except OSError:
        return []


def alive_pid(pid: int) -> bool:
    """Running or stopped, not a zombie (/proc state Z): a killed action whose
    frozen parent cannot reap it is dead."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            return f.read().rsplit(b")", 1)[1].split()[0] != b"Z"
    except OSError:
        return False


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--events", default="")
    ap.add_argument("--late-events", default="", help="events reported after the sleep")
    ap.add_argument("--status", default=None)
    ap.add_argument("--status-seq", default=None)
    ap.add_argument("--state", default=None)
    ap.add_argument("--exit", type=int, default=0)
    ap.add_argument("--sleep", type=float, default=0.0)
    ap.add_argument("--cost", type=float, default=None)
    ap.add_argument("--log", default=None)
    ap.add_argument("--hang", action="store_true")
    ap.add_argument("--ignore-term", action="store_true")
    ap.add_argument("--spawn-child", default=None, metavar="PIDFILE")
    ap.add_argument("--speed", type=float, default=None)
    ap.add_argument(
        "--hang-first", default=None, metavar="STATEFILE", help="hang on the first run only"
    )
    ap.add_argument("--events-seq", default=None, help="k-th run reports the k-th '|' group")
    ap.add_argument("--event-from-env", default=None, metavar="VAR", help="report $VAR as an event")
    ap.add_argument("--touch", default=None, help="create this file once running")
    ap.add_argument("--wait-file", default=None, help="finish only once this file exists")
    ap.add_argument(
        "--check-dead",
        default=None,
        metavar="LOG",
        help="log how many processes started in another action's --log are still alive",
    )
    a = ap.parse_args()
    rid = os.environ.get("RTM_REQUEST_ID", "?")
    if a.log:
        with open(a.log, "a", encoding="utf-8") as f:
            f.write(f"{rid} start {os.getpid()}\n")
    if a.check_dead and a.log:
        alive = sum(alive_pid(pid) for pid in started_pids(a.check_dead))
        with open(a.log, "a", encoding="utf-8") as f:
            f.write(f"{rid} alive {alive}\n")
    if a.hang_first:
        first = not os.path.exists(a.hang_first)
        open(a.hang_first, "a").close()
        a.hang = a.hang or first
    if a.ignore_term:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if a.spawn_child:
        child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
        with open(a.spawn_child, "w", encoding="utf-8") as f:
            f.write(str(child.pid))
    events = a.events
    if a.events_seq:
        groups = a.events_seq.split("|")
        k = 0
        if a.state and os.path.exists(a.state + ".events"):
            with open(a.state + ".events", encoding="utf-8") as f:
                k = int(f.read() or 0)
        if a.state:
            with open(a.state + ".events", "w", encoding="utf-8") as f:
                f.write(str(k + 1))
        events = groups[min(k, len(groups) - 1)]
    if a.event_from_env:
        events = ",".join(filter(None, [events, os.environ.get(a.event_from_env, "")]))
    for e in filter(None, events.split(",")):
        say({"event": e})
    say({"progress": 0.5, "message": "working"})
    if a.touch:
        open(a.touch, "w").close()
    while a.wait_file and not os.path.exists(a.wait_file):
        time.sleep(0.01)
    if a.hang:
        while True:
            time.sleep(0.05)
    end = time.monotonic() + a.sleep
    while time.monotonic() < end:
        time.sleep(min(0.01, max(end - time.monotonic(), 0)))
    for e in filter(None, a.late_events.split(",")):
        say({"event": e})
    status = a.status
    if a.status_seq:
        seq = a.status_seq.split(",")
        k = 0
        if a.state and os.path.exists(a.state):
            with open(a.state, encoding="utf-8") as f:
                k = int(f.read() or 0)
        if a.state:
            with open(a.state, "w", encoding="utf-8") as f:
                f.write(str(k + 1))
        status = seq[min(k, len(seq) - 1)]
    if a.log:
        with open(a.log, "a", encoding="utf-8") as f:
            f.write(f"{rid} end {os.getpid()}\n")
    if status is not None:
        out = {"status": status}
        if a.cost is not None:
            out["cost"] = a.cost
        say(out)
    return a.exit


if __name__ == "__main__":
    raise SystemExit(main())

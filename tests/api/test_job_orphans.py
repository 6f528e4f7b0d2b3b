"""An analysis job's process dies with the service that started it, even
when the service is killed with SIGKILL (no clean-up code of its runs): a
job left running would go on using a core and up to its memory limit for
nobody (docs/security.md, "Processes and fencing")."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

OWNER = textwrap.dedent(
    """
    import json, sys, time
    from backend.petri.io import load_net_text
    from backend.services.jobs import JobManager

    n = 30  # 2**30 markings: the exploration outlives the test
    places = [{"id": f"a{i}", "initial_tokens": 1} for i in range(n)]
    places += [{"id": f"b{i}"} for i in range(n)]
    transitions = [{"id": f"{k}{i}"} for k in "fg" for i in range(n)]
    arcs = []
    for i in range(n):
        arcs += [{"source": f"a{i}", "target": f"f{i}"}, {"source": f"f{i}", "target": f"b{i}"},
                 {"source": f"b{i}", "target": f"g{i}"}, {"source": f"g{i}", "target": f"a{i}"}]
    doc = load_net_text(json.dumps({"name": "cycles", "net": {
        "places": places, "transitions": transitions, "arcs": arcs}})).model_dump(mode="json")
    pool = JobManager(max_workers=1, memory_limit_bytes=None)
    job = pool.submit("qualitative", "cycles", doc, {"max_states": 10**9})
    while not job.progress:  # the child is past its imports and exploring
        time.sleep(0.05)
    print(job._process.pid, flush=True)
    time.sleep(1000)
    """
)


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_a_job_process_dies_when_its_service_is_killed() -> None:
    owner = subprocess.Popen(
        [sys.executable, "-c", OWNER], cwd=ROOT, stdout=subprocess.PIPE, text=True
    )
    try:
        line = owner.stdout.readline() if owner.stdout else ""
        assert line.strip().isdigit(), "the job never reported progress"
        child = int(line)
        assert _alive(child)
        os.kill(owner.pid, signal.SIGKILL)
        owner.wait(10)
        deadline = time.monotonic() + 10
        while _alive(child) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(child), f"job process {child} outlived its killed service"
    finally:
        if owner.poll() is None:
            owner.kill()
        if owner.stdout:
            owner.stdout.close()

"""An analysis job's process dies with the service that started it, even
when the service is killed with SIGKILL (no clean-up code of its runs): a
job left running would go on using a core and up to its memory limit for
nobody (docs/security.md, "Processes and fencing")."""

from __future__ import annotations

import signal
import sys
import textwrap

from backend import launch
from tests.conftest import pid_alive, wait_until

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


def test_a_job_process_dies_when_its_service_is_killed() -> None:
    with launch.Launched([sys.executable, "-c", OWNER], name="the job's owner") as owner:
        child = int(owner.wait_line(lambda line: line.strip().isdigit(), 60))
        assert pid_alive(child)
        owner.send(signal.SIGKILL)
        owner.wait_exit(10)
        # the job is in the owner's process group: only the stop at the end kills the group
        wait_until(lambda: not pid_alive(child), 10, f"job process {child} to die with its service")

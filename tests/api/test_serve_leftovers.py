"""kill -9 of a real ``rtm serve`` whose local process has grandchildren
(``sh -c "sleep 1000 & sleep 1000; wait"``): the kernel's parent-death
signal reaches only the shell, the sleeps live on with PPID 1; the next
start on the same data directory kills them all. Processes are found
independently of the code under test, by a marker in their environment."""

from __future__ import annotations

import contextlib
import os
import signal
import uuid
from pathlib import Path

import pytest

from tests.conftest import local_serve, processes_with_env, wait_until


def marked(mark: str) -> dict[int, int]:
    """Live processes with HYGIENE_MARK=mark: pid -> start time (clock ticks)."""
    return processes_with_env("HYGIENE_MARK", mark)


@pytest.mark.slow
def test_grandchildren_of_a_killed_service_die_at_its_next_start(tmp_path: Path) -> None:
    mark = uuid.uuid4().hex
    local = f"""
[[process]]
name = "family"
argv = ["sh", "-c", "sleep 1000 & sleep 1000; wait"]
env = {{ HYGIENE_MARK = "{mark}" }}
"""
    first = local_serve(tmp_path, local)
    second = None
    try:
        wait_until(lambda: len(marked(mark)) == 3, 30, "sh and its two sleeps")
        old = marked(mark)
        first.send(signal.SIGKILL)  # no shutdown runs
        first.wait_exit(10)
        # the shell got the parent-death signal; its children did not
        wait_until(lambda: len(set(marked(mark)) & set(old)) == 2, 30, "the orphaned sleeps")
        second = local_serve(tmp_path, local)

        def old_gone() -> bool:
            now = marked(mark)
            return not any(now.get(pid) == started for pid, started in old.items())

        wait_until(old_gone, 30, "the previous service's sleeps to be killed")
        assert len(marked(mark)) == 3  # the new service's own family runs
    finally:
        if second is not None:
            second.stop()
        first.stop()
        for pid in marked(mark):
            with contextlib.suppress(ProcessLookupError):  # it may end meanwhile
                os.kill(pid, signal.SIGKILL)

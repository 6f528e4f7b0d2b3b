"""The suite's own process probes, on the races a loaded CI machine hits."""

import builtins
import os
import subprocess
import sys

from tests.conftest import pid_alive


def test_pid_alive_is_false_for_a_process_reaped_between_the_probe_and_the_read(monkeypatch):
    # /proc/PID/stat opened while the process lives, read after it is reaped:
    # the kernel answers the read with ESRCH, which is "gone", not an error
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    with open(f"/proc/{child.pid}/stat", encoding="ascii") as opened_early:
        assert pid_alive(child.pid)
        child.kill()
        child.wait()
        real_open = builtins.open

        def open_as_before_the_reap(path, *args, **kwargs):
            if path == f"/proc/{child.pid}/stat":
                return opened_early
            return real_open(path, *args, **kwargs)

        monkeypatch.setattr(builtins, "open", open_as_before_the_reap)
        monkeypatch.setattr("os.kill", lambda pid, sig: None)  # kill(0) passed before the reap
        assert pid_alive(child.pid) is False


def test_pid_alive_is_false_for_a_reaped_process_and_true_for_this_one():
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    assert pid_alive(child.pid) is False
    assert pid_alive(os.getpid()) is True

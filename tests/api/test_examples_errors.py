"""The example scripts fail with one clear line and exit 2, not a traceback:
no service at $RTM_URL, a net file that does not exist (a refused request
prints its method, path, status and the service's message: examples/_cli.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import free_port, run_example

SCRIPTS = ["run_net.py", "step_by_step.py", "learn_by_running.py", "puma_learning.py"]


@pytest.mark.parametrize("script", SCRIPTS)
def test_no_service_is_one_line_and_exit_2(script: str) -> None:
    url = f"http://127.0.0.1:{free_port()}"
    r = run_example(script, url=url)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and url in r.stderr


def test_missing_net_file_is_named(tmp_path: Path) -> None:
    missing = tmp_path / "nope.json"
    r = run_example("run_net.py", "--net", str(missing), url=f"http://127.0.0.1:{free_port()}")
    assert r.returncode == 2 and str(missing) in r.stderr and "Traceback" not in r.stderr

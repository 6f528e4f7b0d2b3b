"""The example scripts fail with one clear line and exit 2, not a traceback:
no service at $RTM_URL, a net file that does not exist (a refused request
prints its method, path, status and the service's message: examples/_cli.py)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import free_port as _free_port

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = ["run_net.py", "step_by_step.py", "learn_by_running.py", "puma_learning.py"]


def _run(script: str, *args: str, url: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(ROOT / "examples" / script), *args],
        env={**os.environ, "RTM_URL": url},
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


@pytest.mark.parametrize("script", SCRIPTS)
def test_no_service_is_one_line_and_exit_2(script: str) -> None:
    url = f"http://127.0.0.1:{_free_port()}"
    r = _run(script, url=url)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and url in r.stderr


def test_missing_net_file_is_named(tmp_path: Path) -> None:
    missing = tmp_path / "nope.json"
    r = _run("run_net.py", "--net", str(missing), url=f"http://127.0.0.1:{_free_port()}")
    assert r.returncode == 2 and str(missing) in r.stderr and "Traceback" not in r.stderr

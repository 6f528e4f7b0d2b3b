"""./scripts/run.sh installs on a fresh checkout, skips the install when the
installed package is current (same pyproject.toml, C kernels and Python),
installs again when pyproject.toml or a C kernel changed, and always ends in `rtm serve` with the
arguments given. Run in a copy of the script with stand-ins for python3's
venv and pip and for rtm, which record how they were called."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

FAKE_PYTHON = """#!/bin/sh
# python3 stand-in: -c runs the real one (the version check); -m venv makes a .venv of stand-ins.
if [ "$1" = "-c" ]; then exec {real} "$@"; fi
echo "python3 $*" >> "$LOG"
if [ "$1" = "-m" ] && [ "$2" = "venv" ]; then
  mkdir -p .venv/bin
  printf '#!/bin/sh\\necho "venv-python $*" >> "$LOG"\\n' > .venv/bin/python
  printf '#!/bin/sh\\necho "rtm $*" >> "$LOG"\\n' > .venv/bin/rtm
  chmod +x .venv/bin/python .venv/bin/rtm
fi
"""


def _checkout(tmp_path: Path) -> tuple[Path, dict[str, str]]:
    repo = tmp_path / "repo"
    (repo / "scripts").mkdir(parents=True)
    shutil.copy(ROOT / "scripts" / "run.sh", repo / "scripts" / "run.sh")
    (repo / "pyproject.toml").write_text('[project]\nname = "rtm"\n')
    (repo / "backend" / "analysis").mkdir(parents=True)
    (repo / "backend" / "analysis" / "_reach.c").write_text("int rtm_bfs(void);\n")
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    fake = bin_dir / "python3"
    fake.write_text(FAKE_PYTHON.format(real=sys.executable))
    fake.chmod(0o755)
    env = {**os.environ, "PATH": f"{bin_dir}:{os.environ['PATH']}", "LOG": str(tmp_path / "log")}
    return repo, env


def _run(repo: Path, env: dict[str, str], *args: str) -> list[str]:
    log = Path(env["LOG"])
    log.unlink(missing_ok=True)
    subprocess.run(
        ["bash", str(repo / "scripts" / "run.sh"), *args],
        env=env,
        check=True,
        timeout=60,
        capture_output=True,
    )
    return log.read_text().splitlines()


def test_install_once_then_start_at_once_until_pyproject_or_a_c_kernel_changes(tmp_path):
    repo, env = _checkout(tmp_path)
    first = _run(repo, env, "--port", "8001")
    assert first[0] == "python3 -m venv .venv"
    assert "venv-python -m pip install --quiet -e ." in first
    assert first[-1] == "rtm serve --port 8001"
    again = _run(repo, env, "--no-robot")
    assert again == ["rtm serve --no-robot"]  # no venv, no pip: current
    (repo / "pyproject.toml").write_text('[project]\nname = "rtm"\ndependencies = ["numpy"]\n')
    changed = _run(repo, env)
    assert "venv-python -m pip install --quiet -e ." in changed and changed[-1] == "rtm serve"
    assert _run(repo, env) == ["rtm serve"]
    # a changed C kernel is compiled by the install: a stale library would stay
    (repo / "backend" / "analysis" / "_reach.c").write_text("int rtm_bfs(int);\n")
    assert "venv-python -m pip install --quiet -e ." in _run(repo, env)
    assert _run(repo, env) == ["rtm serve"]
    (repo / ".venv" / "bin" / "rtm").unlink()  # a broken .venv installs again too
    assert "venv-python -m pip install --quiet -e ." in _run(repo, env)

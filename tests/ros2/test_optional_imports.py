"""Zenoh and rosbags are optional: without the Zenoh flags and entries, the
service, ``rtm run`` and the task server never import them."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

PROBE = """
import sys
from backend.api.app import create_app
from backend.services import Services, Settings
import backend.commands.serve, backend.commands.run, backend.commands.task_server
from backend.executor.locations import load_locations
from backend.taskserver.transports import client_of
from backend.taskserver.server import TaskServer
from backend.taskserver.config import load_config
import tempfile, pathlib
d = pathlib.Path(tempfile.mkdtemp())
services = Services.open(Settings(data=d, local_processes=None))
create_app(services=services)
locs = load_locations("nets/examples/exec/locations.toml")
for name, a in locs.servers.items():
    client_of(name, a)
TaskServer(load_config("nets/examples/exec/tasks_arm.toml"), "token-0123456789")
services.close()
loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("zenoh", "rosbags"))
print(loaded)
"""


def test_no_zenoh_or_rosbags_without_zenoh_settings():
    out = subprocess.run(
        [sys.executable, "-c", PROBE], cwd=REPO, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[]"

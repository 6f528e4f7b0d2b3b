"""The service tells the editor where the 3D scene is, once the robot runs."""

from __future__ import annotations

import sys
from pathlib import Path

from backend.services.processes import Supervisor, parse_local

LOCAL = {
    "process": [
        {
            "name": "robot",
            "kind": "robot",
            "argv": [sys.executable, "-c", "pass", "{viser_port}"],
        },
        {"name": "other", "kind": "other", "argv": [sys.executable, "-c", "pass"]},
    ]
}


def test_viser_url_only_while_a_robot_process_serving_a_scene_runs(tmp_path: Path) -> None:
    sup = Supervisor(parse_local(LOCAL), data=tmp_path, root=tmp_path, viser_port=18123)
    assert sup.viser_url() is None  # nothing started yet
    sup.children["other"].state = "running"
    assert sup.viser_url() is None  # not the robot
    sup.children["robot"].state = "running"
    assert sup.viser_url() == "http://127.0.0.1:18123/"
    sup.children["robot"].state = "exited"
    assert sup.viser_url() is None

"""The arm and vision task servers of nets/examples/exec for ``rtm run`` on
pick_place.json, shared by the modules of this folder."""

from __future__ import annotations

from collections.abc import Iterator
from types import SimpleNamespace

import pytest

from tests.conftest import EXAMPLES, start_task_server

ACT = str(EXAMPLES / "exec" / "actions" / "act.py")
CLI_TOKEN = "cli-test-token-42"


@pytest.fixture(scope="module")
def pick_place_servers(tmp_path_factory: pytest.TempPathFactory) -> Iterator[SimpleNamespace]:
    """The servers and their location file; the first grasp of the module errs
    (its state file ``grasp_state`` absent), the next succeeds, and so on."""
    tmp_path = tmp_path_factory.mktemp("servers")
    arm_actions = f"""
[[action]]
name = "grasp_object"
primitive_task = "grasp"
argv = ["{{python}}", "{ACT}", "--status-seq", "error,success", "--state", "{tmp_path / "n"}", "--cost", "{{force}}"]
status_from = "both"
[action.parameters]
force = {{ type = "float", min = 0, max = 1 }}

[[action]]
name = "go_home"
argv = ["{{python}}", "{ACT}"]
"""
    vision_actions = f"""
[[action]]
name = "locate_blob"
argv = ["{{python}}", "{ACT}", "--events", "object_seen", "--status", "success"]
status_from = "json_lines"
"""
    with (
        start_task_server(tmp_path, "arm", arm_actions, token=CLI_TOKEN) as arm,
        start_task_server(tmp_path, "vision", vision_actions, token=CLI_TOKEN) as vis,
    ):
        loc = tmp_path / "LOC.toml"
        loc.write_text(
            f'[servers.arm]\nurl = "{arm.url}"\ntoken = "{CLI_TOKEN}"\n'
            f'[servers.vision]\nurl = "{vis.url}"\ntoken = "{CLI_TOKEN}"\n'
            '[actions]\ngrasp_object = "arm"\ngo_home = "arm"\nlocate_blob = "vision"\n',
            encoding="utf-8",
        )
        yield SimpleNamespace(loc=loc, grasp_state=tmp_path / "n")

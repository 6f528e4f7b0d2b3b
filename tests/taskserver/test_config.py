"""Task description parsing and parameter validation (pure, no process)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from backend.taskserver.config import ConfigError, build_argv, load_config, parse_config

EXEC = Path(__file__).resolve().parents[2] / "nets" / "examples" / "exec"


def test_example_task_files_load():
    arm = load_config(EXEC / "tasks_arm.toml")
    assert arm.server.name == "arm" and arm.server.dead_after_s == pytest.approx(1.5)
    grasp = arm.find("grasp_object")
    assert grasp is not None and grasp.exit_codes == {0: "success", 1: "failure", 2: "error"}
    argv = build_argv(arm, grasp, {"force": 0.25}, "r:1")
    assert argv[0] == sys.executable and argv[-1] == "0.25"
    assert build_argv(arm, grasp, {}, "r:1")[-1] == "0.5"  # the declared default
    load_config(EXEC / "tasks_vision.toml")


def cfg(**action):
    return parse_config({"action": [{"name": "a", "argv": ["x"], **action}]}, "T.toml")


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"action": [{"name": "a"}]}, "T.toml: action[a].argv: argv is required"),
        (
            {"action": [{"name": "a", "argv": ["{p}"]}]},
            "argv uses {p}, which is not a declared parameter",
        ),
        (
            {"action": [{"name": "a", "argv": ["x"], "shell": "rm -rf /"}]},
            "action[a].shell: unknown key",
        ),
        (
            {"action": [{"name": "a", "argv": ["x"]}, {"name": "a", "argv": ["y"]}]},
            "action 'a' is declared twice",
        ),
        ({"server": {"token": "short"}}, "server.token: String should have at least 8"),
        (
            {"action": [{"name": "a", "argv": ["x"], "status_from": "magic"}]},
            "action[a].status_from",
        ),
        (
            {"action": [{"name": "a", "argv": ["x"], "exit_codes": {"0": "fine"}}]},
            "action[a].exit_codes.0",
        ),
    ],
)
def test_bad_task_descriptions_name_the_element(data, message):
    with pytest.raises(ConfigError) as err:
        parse_config(data, "T.toml")
    assert message in str(err.value)


def test_parameter_validation():
    c = cfg(
        argv=["run", "--n={n}", "{mode}", "{flag}", "{name}"],
        parameters={
            "n": {"type": "int", "min": 1, "max": 5},
            "mode": {"type": "str", "choices": ["fast", "slow"]},
            "flag": {"type": "bool", "default": False},
            "name": {"type": "str", "pattern": "[a-z]+"},
        },
    )
    spec = c.action[0]
    assert build_argv(c, spec, {"n": 3, "mode": "fast", "name": "abc"}, "r") == [
        "run",
        "--n=3",
        "fast",
        "false",
        "abc",
    ]
    bad = [
        ({"n": 0, "mode": "fast", "name": "a"}, "parameter n: 0 is below the minimum 1"),
        ({"n": 2.5, "mode": "fast", "name": "a"}, "parameter n: must be an integer"),
        ({"n": 2, "mode": "warp", "name": "a"}, "parameter mode: 'warp' is not one of"),
        ({"n": 2, "mode": "fast", "name": "A; rm"}, "does not match"),
        ({"n": 2, "mode": "fast", "name": "a", "flag": "yes"}, "must be true or false"),
        ({"n": True, "mode": "fast", "name": "a"}, "must be a number"),
    ]
    for params, message in bad:
        with pytest.raises(ConfigError, match=message):
            build_argv(c, spec, params, "r")


def test_missing_file_and_bad_toml(tmp_path):
    with pytest.raises(ConfigError, match="cannot read file"):
        load_config(tmp_path / "nope.toml")
    (tmp_path / "x.toml").write_text("[[action]\n")
    with pytest.raises(ConfigError, match="invalid TOML"):
        load_config(tmp_path / "x.toml")

"""``rtm task-server``: parameters are finite numbers. NaN and infinities
compare False with every bound, so ``force = NaN`` passed ``min = 0, max =
1`` and reached the action's command line (``--cost nan``); a NaN bound or
default in the task description was accepted too, and a default outside
its own bounds was only refused when a request relied on it."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from backend.taskserver.config import ConfigError, build_argv, parse_config

ROOT = Path(__file__).resolve().parents[2]


def config(**param: object):  # type: ignore[no-untyped-def]
    return parse_config(
        {
            "server": {"name": "arm", "token": "a-long-enough-token"},
            "action": [
                {"name": "grasp", "argv": ["act", "{force}"], "parameters": {"force": param}}
            ],
        }
    )


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_a_request_with_a_non_finite_number_is_refused(value: float) -> None:
    for spec in ({"type": "float", "min": 0, "max": 1}, {"type": "float"}, {"type": "int"}):
        c = config(**spec)
        with pytest.raises(ConfigError, match="parameter force: must be a finite number"):
            build_argv(c, c.action[0], {"force": value}, "r1")
    c = config(type="float", min=0, max=1)
    assert build_argv(c, c.action[0], {"force": 0.25}, "r1") == ["act", "0.25"]


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ({"type": "float", "min": math.nan}, "min"),
        ({"type": "float", "max": math.inf}, "max"),
        ({"type": "float", "default": math.nan}, "must be a finite number"),
        ({"type": "float", "max": 1, "default": 5}, "above the maximum 1"),
        ({"type": "int", "default": "x"}, "must be a number"),
    ],
)
def test_a_bad_bound_or_default_is_refused_when_the_file_is_loaded(
    spec: dict[str, object], message: str
) -> None:
    with pytest.raises(ConfigError, match=message) as err:
        config(**spec)
    assert "force" in str(err.value)


def test_the_command_refuses_a_nan_default_with_exit_2(tmp_path: Path) -> None:
    toml = tmp_path / "tasks.toml"
    toml.write_text(
        '[server]\nname = "arm"\ntoken = "a-long-enough-token"\n'
        '[[action]]\nname = "grasp"\nargv = ["act", "{force}"]\n'
        '[action.parameters]\nforce = { type = "float", default = nan }\n',
        encoding="utf-8",
    )
    r = subprocess.run(
        [sys.executable, "-m", "backend.cli", "task-server", "--config", str(toml), "--port", "0"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert "force" in r.stderr and "finite" in r.stderr and "Traceback" not in r.stderr
    assert "listening on" not in r.stdout

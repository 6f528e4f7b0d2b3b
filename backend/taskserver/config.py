"""The task description file of a PN Task Server (paper IV.B).

"Every primitive task execution request translates to a native Unix
operating system command"; the server finds it in its task description
file. Format (TOML)::

    [server]
    name = "arm"
    token = "..."            # optional: generated and printed once when absent
    heartbeat_s = 0.5        # heartbeat period, both ways
    dead_after_missed = 3    # the peer is dead after that many missed beats
    lease_s = 1.5            # actions are killed when not renewed that long
                             # (default: heartbeat_s * dead_after_missed)

    [[action]]
    name = "move"
    primitive_task = "move"  # the primitive-task place it translates
    argv = ["{python}", "actions/act.py", "--speed", "{speed}"]
    timeout_s = 10
    cwd = "."                # relative to this file
    env = { ROBOT = "puma" }
    status_from = "both"     # exit_code | json_lines | both
    exit_codes = { 0 = "success", 1 = "failure", 2 = "error" }
    suspendable = true       # SIGSTOP/SIGCONT on pause
    [action.parameters]
    speed = { type = "float", min = 0, max = 1, default = 0.5 }

``argv`` is an argument list, never a shell line; ``{name}`` placeholders are
declared parameters or the built-ins ``{python}`` (this interpreter),
``{request_id}`` and ``{config_dir}``.
"""

from __future__ import annotations

import ipaddress
import math
import re
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import ClassVar, Literal

from pydantic import Field, JsonValue, ValidationInfo, field_validator, model_validator

from backend.petri.action_reports import ActionStatus
from backend.petri.errors import NetError
from backend.petri.tomlfile import TomlModel, read_toml, validate_toml
from backend.taskserver.ros2_spec import Kind, Ros2Target

PLACEHOLDER = re.compile(r"\{([A-Za-z_][A-Za-z0-9_]*)\}")
BUILTINS = frozenset({"python", "request_id", "config_dir"})


class ConfigError(NetError):
    """Bad task description or bad request: names the element and the problem."""


class ParamSpec(TomlModel):
    """A declared parameter: type and bounds, choices or pattern, default."""

    type: Literal["float", "int", "str", "bool"]
    # NaN or an infinity compares False with everything: no bound at all.
    min: float | None = Field(default=None, allow_inf_nan=False)
    max: float | None = Field(default=None, allow_inf_nan=False)
    choices: list[str | int | float] | None = None
    pattern: str | None = None
    default: JsonValue = None


class ActionSpec(TomlModel):
    """One primitive action: its command, parameters, timeout, cwd, env and status detection.

    ``kind = "ros2_action"`` or ``"ros2_service"`` calls a ROS 2 action or
    service instead of a command (``[action.ros2]``,
    :mod:`backend.taskserver.ros2_spec`).
    """

    name: str = Field(min_length=1)
    primitive_task: str = ""
    kind: Kind = "command"
    argv: list[str] = Field(default=None, validate_default=True)  # type: ignore[assignment]
    ros2: Ros2Target | None = Field(default=None, validate_default=True)
    parameters: dict[str, ParamSpec] = Field(default_factory=dict)
    timeout_s: float = Field(default=60.0, gt=0)
    cwd: str | None = None
    env: dict[str, str] = Field(default_factory=dict)
    inherit_env: bool = True
    status_from: Literal["exit_code", "json_lines", "both"] = "exit_code"
    exit_codes: dict[int, ActionStatus] = Field(default_factory=lambda: {0: "success"})
    suspendable: bool = False
    kill_grace_s: float = Field(default=2.0, ge=0)

    @field_validator("argv", mode="before")
    @classmethod
    def _argv(cls, argv: object, info: ValidationInfo) -> object:
        if info.data.get("kind", "command") != "command":
            if argv is not None:
                raise ValueError("a ROS 2 action or service takes no argv")
            return []
        if argv is None:
            raise ValueError("argv is required")
        if isinstance(argv, list) and not argv:
            raise ValueError("argv must not be empty")
        return argv

    @field_validator("ros2")
    @classmethod
    def _ros2(cls, ros2: Ros2Target | None, info: ValidationInfo) -> Ros2Target | None:
        kind = info.data.get("kind", "command")
        if kind == "command" and ros2 is not None:
            raise ValueError('[action.ros2] needs kind = "ros2_action" or "ros2_service"')
        if kind != "command" and ros2 is None:
            raise ValueError(f"kind = {kind!r} needs an [action.ros2] table")
        if ros2 is not None and ros2.type.split("/")[1] != kind.removeprefix("ros2_").replace(
            "service", "srv"
        ):
            what = "an action" if kind == "ros2_action" else "a service"
            raise ValueError(f"type {ros2.type!r} is not {what} type")
        return ros2

    @model_validator(mode="after")
    def _placeholders(self) -> ActionSpec:
        if self.ros2 is not None:
            for name in sorted(self.ros2.placeholders() - set(self.parameters)):
                raise ValueError(f"ros2.goal uses {{{name}}}, which is not a declared parameter")
        for arg in self.argv:
            for name in PLACEHOLDER.findall(arg):
                if name not in self.parameters and name not in BUILTINS:
                    raise ValueError(f"argv uses {{{name}}}, which is not a declared parameter")
        # A default is a value like any other: refused here, not at the
        # first request that relies on it.
        for name, spec in self.parameters.items():
            if spec.default is not None:
                try:
                    _check_value(self.name, name, spec, spec.default)
                except ConfigError as err:
                    raise ValueError(f"parameter {name} default: {err.problem}") from None
        return self


class ServerSpec(TomlModel):
    """The ``[server]`` table: name, token, heartbeat settings."""

    name: str = "task-server"
    token: str | None = Field(default=None, min_length=8)
    heartbeat_s: float = Field(default=0.5, gt=0)
    dead_after_missed: int = Field(default=3, ge=1)
    keep_results: int = Field(default=10000, ge=1)
    lease_s: float | None = Field(default=None, gt=0)

    @property
    def dead_after_s(self) -> float:
        return self.heartbeat_s * self.dead_after_missed

    @property
    def effective_lease_s(self) -> float:
        """How long the warden lets actions run without a renewal (the
        client's ``dead_after_s`` unless ``lease_s`` is set)."""
        return self.lease_s if self.lease_s is not None else self.dead_after_s


class TaskConfig(TomlModel):
    """A whole task description file."""

    sections: ClassVar[str] = "[server] and [[action]]"

    server: ServerSpec = Field(default_factory=ServerSpec)
    action: list[ActionSpec] = Field(default_factory=list)
    config_dir: str = "."

    @model_validator(mode="after")
    def _ros2_files(self) -> TaskConfig:
        for action in self.action:
            for path in action.ros2.definitions if action.ros2 else []:
                if not (Path(self.config_dir) / path).is_file():
                    raise ValueError(f"action {action.name}: ros2.definitions: no file {path}")
        return self

    @model_validator(mode="after")
    def _unique(self) -> TaskConfig:
        names = [a.name for a in self.action]
        for n in names:
            if names.count(n) > 1:
                raise ValueError(f"action {n!r} is declared twice")
        return self

    def find(self, name: str) -> ActionSpec | None:
        return next((a for a in self.action if a.name == name), None)


def parse_config(data: object, source: str = "tasks", config_dir: str = ".") -> TaskConfig:
    """Validate a parsed task description; raise ConfigError naming the element."""
    if not isinstance(data, dict):
        raise ConfigError(source, "must be a table")
    return validate_toml(TaskConfig, {**data, "config_dir": config_dir}, source, ConfigError)


def load_config(path: str | Path) -> TaskConfig:
    """Read and validate a task description file."""
    p = Path(path)
    data = read_toml(p, "file", ConfigError)
    return parse_config(data, str(p), str(p.resolve().parent))


MIN_TOKEN_CHARS = 32
# Tokens the examples and docs ship with start with this: whoever has read
# them knows the token.
EXAMPLE_TOKEN_MARK = "change-me"
# A number wider than this is no robot's parameter (and str() of an int
# of more than 4300 digits raises).
MAX_NUMBER_ABS = 1e15


def is_loopback_host(host: str) -> bool:
    """Whether an address to bind reaches only this machine."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def token_weakness(token: str) -> str | None:
    """Why ``token`` is too weak to guard a service reachable off loopback,
    or None when it is strong enough (at least 32 characters, not one of
    the examples' placeholders)."""
    if EXAMPLE_TOKEN_MARK in token.lower():
        return f"is an example placeholder ({EXAMPLE_TOKEN_MARK}...): set a secret of your own"
    if len(token) < MIN_TOKEN_CHARS:
        return f"is {len(token)} characters long, at least {MIN_TOKEN_CHARS} are required"
    return None


def _check_value(action: str, name: str, spec: ParamSpec, value: JsonValue) -> str:
    where = f"action {action} parameter {name}"
    if spec.type == "bool":
        if not isinstance(value, bool):
            raise ConfigError(where, f"must be true or false, got {value!r}")
        return "true" if value else "false"
    if spec.type in ("int", "float"):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(where, f"must be a number, got {value!r}")
        if not math.isfinite(value) or abs(value) > MAX_NUMBER_ABS:
            raise ConfigError(where, f"must be a finite number of at most 1e15, got {value!r:.40}")
        if spec.type == "int" and not float(value).is_integer():
            raise ConfigError(where, f"must be an integer, got {value!r}")
        if spec.min is not None and value < spec.min:
            raise ConfigError(where, f"{value!r} is below the minimum {spec.min:g}")
        if spec.max is not None and value > spec.max:
            raise ConfigError(where, f"{value!r} is above the maximum {spec.max:g}")
        text = str(int(value)) if spec.type == "int" else repr(float(value))
    else:
        if not isinstance(value, str):
            raise ConfigError(where, f"must be a string, got {value!r}")
        if "\x00" in value:  # no argv entry can hold one (execve)
            raise ConfigError(where, "must not contain a NUL byte")
        if spec.pattern is not None and re.fullmatch(spec.pattern, value) is None:
            raise ConfigError(where, f"{value!r} does not match {spec.pattern!r}")
        text = value
    if spec.choices is not None and value not in spec.choices:
        raise ConfigError(where, f"{value!r} is not one of {spec.choices}")
    return text


def checked_parameters(
    spec: ActionSpec, parameters: Mapping[str, JsonValue]
) -> dict[str, tuple[JsonValue, str]]:
    """Each declared parameter's value (given, else its default), checked: (value, text).

    Raises:
        ConfigError: an undeclared, missing or invalid parameter.
    """
    for name in parameters:
        if name not in spec.parameters:
            raise ConfigError(f"action {spec.name} parameter {name}", "not declared")
    values: dict[str, tuple[JsonValue, str]] = {}
    for name, ps in spec.parameters.items():
        if name in parameters:
            value = parameters[name]
        elif ps.default is not None:
            value = ps.default
        else:
            raise ConfigError(f"action {spec.name} parameter {name}", "required, not given")
        values[name] = (value, _check_value(spec.name, name, ps, value))
    return values


def build_argv(
    config: TaskConfig, spec: ActionSpec, parameters: Mapping[str, JsonValue], request_id: str
) -> list[str]:
    """The argument list for one request, parameters validated and substituted.

    Raises:
        ConfigError: an undeclared, missing or invalid parameter.
    """
    values: dict[str, str] = {
        "python": sys.executable,
        "request_id": request_id,
        "config_dir": config.config_dir,
    }
    values.update({n: text for n, (_, text) in checked_parameters(spec, parameters).items()})
    return [PLACEHOLDER.sub(lambda m: values[m.group(1)], arg) for arg in spec.argv]

"""The ``[action.ros2]`` table: a primitive action that is a ROS 2 action or service.

In the task description file::

    [[action]]
    name = "navigate"
    primitive_task = "move"
    kind = "ros2_action"                 # or "ros2_service"
    timeout_s = 120
    [action.parameters]
    x = { type = "float" }
    [action.ros2]
    name = "/navigate_to_pose"           # the ROS name of the action (or service)
    type = "nav2_msgs/action/NavigateToPose"
    definitions = ["interfaces/nav2_msgs/action/NavigateToPose.action"]
    connect = ["tcp/127.0.0.1:7447"]     # the Zenoh router of the ROS 2 system
    style = "rmw_zenoh"                  # or "bridge" (zenoh-bridge-ros2dds)
    domain = 0
    feedback_event = "moving"            # an event per feedback message
    goal = { pose = { header = { frame_id = "map" }, pose = { position = { x = "{x}" } } } }

The goal (or request) is ``goal`` with each ``"{name}"`` replaced by the
value of the declared parameter ``name`` (its type kept); fields left out
take ROS's defaults. Definitions are read from the files named (paths
relative to the task file) or rosbags' standard store ``store``; nothing is
fetched at run time.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Literal

from pydantic import Field, JsonValue, field_validator

from backend.petri.tomlfile import TomlModel
from backend.ros2 import DEFAULT_STORE, RosNameError, Store, fully_qualified
from backend.ros2.names import split_type

Kind = Literal["command", "ros2_action", "ros2_service"]
WHOLE = re.compile(r"\{([A-Za-z_][A-Za-z0-9_]*)\}")


class Ros2Target(TomlModel):
    """Where and what to call: the ROS name and type, the Zenoh session, the goal template."""

    name: str = Field(description="ROS name of the action or service, e.g. /navigate_to_pose")
    type: str = Field(description="pkg/action/Name or pkg/srv/Name")
    connect: list[str] = Field(default_factory=lambda: ["tcp/127.0.0.1:7447"], min_length=1)
    zenoh_config: str | None = None
    style: Literal["rmw_zenoh", "bridge"] = "rmw_zenoh"
    domain: int = Field(default=0, ge=0, le=232)
    namespace: str = ""
    store: Store = DEFAULT_STORE
    definitions: list[str] = Field(default_factory=list)
    goal: dict[str, JsonValue] = Field(
        default_factory=dict, description='the goal or request, with "{parameter}" placeholders'
    )
    feedback_event: str | None = None
    success_field: str | None = Field(
        default=None, description="services: the response's bool field that says success"
    )

    @field_validator("name")
    @classmethod
    def _ros_name(cls, name: str) -> str:
        try:
            return fully_qualified(name)
        except RosNameError as err:
            raise ValueError(str(err)) from None

    @field_validator("type")
    @classmethod
    def _ros_type(cls, type_name: str) -> str:
        try:
            split_type(type_name)
        except RosNameError as err:
            raise ValueError(str(err)) from None
        return type_name

    def placeholders(self) -> set[str]:
        """Parameter names the goal template uses."""
        found: set[str] = set()

        def walk(node: JsonValue) -> None:
            if isinstance(node, dict):
                for v in node.values():
                    walk(v)
            elif isinstance(node, list):
                for v in node:
                    walk(v)
            elif isinstance(node, str):
                found.update(WHOLE.findall(node))

        walk(self.goal)
        return found


def fill(template: JsonValue, values: Mapping[str, JsonValue]) -> JsonValue:
    """The goal: ``template`` with ``"{name}"`` replaced by ``values[name]``.

    A string that is exactly one placeholder takes the value with its type
    (a float stays a float); placeholders inside longer text are written
    as text.

    >>> fill({"pose": {"x": "{x}"}, "frame": "map-{n}"}, {"x": 1.5, "n": 2})
    {'pose': {'x': 1.5}, 'frame': 'map-2'}
    """
    if isinstance(template, dict):
        return {k: fill(v, values) for k, v in template.items()}
    if isinstance(template, list):
        return [fill(v, values) for v in template]
    if isinstance(template, str):
        whole = WHOLE.fullmatch(template)
        if whole:
            return values[whole.group(1)]
        return WHOLE.sub(lambda m: str(values[m.group(1)]), template)
    return template

"""ROS 2 names as rmw_zenoh and zenoh-plugin-ros2dds write them on Zenoh.

Sources: the ROS 2 design article "Topic and Service name mapping"
(fully qualified names), rmw_zenoh's ``docs/design.md`` (key expressions,
liveliness tokens, the compact QoS string) and zenoh-plugin-ros2dds'
README (a ROS name is the key ``[<namespace>/]<name>``).

Topic and service key (rmw_zenoh)::

    <domain>/<fully qualified name without the leading slash>/<DDS type name>/<type hash>

Liveliness token of a node, then of a publisher, subscription, service
server or client (a ``/`` inside a field is written ``%``; an empty field
is ``%``)::

    @ros2_lv/<domain>/<zid>/<nid>/<nid>/NN/<enclave>/<namespace>/<node>
    @ros2_lv/<domain>/<zid>/<nid>/<eid>/<MP|MS|SS|SC>/<enclave>/<namespace>/<node>/<name>/<type>/<hash>/<qos>

Everything here is pure string work: no Zenoh, no I/O.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

ADMIN_SPACE = "@ros2_lv"
EntityKind = Literal["NN", "MP", "MS", "SS", "SC"]

# One token of a ROS name: letters, digits, underscores, not starting with a
# digit (design.ros2.org, "Topic and Service names").
_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_TYPE = re.compile(r"([A-Za-z][A-Za-z0-9_]*)/(msg|srv|action)/([A-Za-z][A-Za-z0-9_]*)")


class RosNameError(ValueError):
    """A ROS name or type name that does not follow the ROS 2 rules."""


def fully_qualified(name: str, namespace: str = "") -> str:
    """The fully qualified ROS name: ``/ns/name`` (relative names join ``namespace``).

    Raises:
        RosNameError: a token is empty or not ``[A-Za-z_][A-Za-z0-9_]*``.

    >>> fully_qualified("chatter", "/robot1")
    '/robot1/chatter'
    >>> fully_qualified("/rtm/records")
    '/rtm/records'
    """
    if not name:
        raise RosNameError("a ROS name must not be empty")
    full = name if name.startswith("/") else f"{namespace.rstrip('/')}/{name}"
    if not full.startswith("/"):
        full = "/" + full
    for token in full[1:].split("/"):
        if not _TOKEN.fullmatch(token):
            raise RosNameError(
                f"ROS name {name!r}: token {token!r} must match [A-Za-z_][A-Za-z0-9_]* "
                "(no empty token, no leading digit)"
            )
    return full


def split_type(type_name: str) -> tuple[str, str, str]:
    """``pkg/msg/Name`` -> ``(pkg, msg, Name)``; raises RosNameError otherwise."""
    m = _TYPE.fullmatch(type_name)
    if m is None:
        raise RosNameError(f"type {type_name!r}: expected <package>/<msg|srv|action>/<Name>")
    return m.group(1), m.group(2), m.group(3)


def dds_type_name(type_name: str) -> str:
    """The DDS (and rmw_zenoh) name of a ROS type.

    >>> dds_type_name("std_msgs/msg/String")
    'std_msgs::msg::dds_::String_'
    >>> dds_type_name("example_interfaces/action/Fibonacci_SendGoal")
    'example_interfaces::action::dds_::Fibonacci_SendGoal_'
    """
    pkg, kind, name = split_type(type_name)
    return f"{pkg}::{kind}::dds_::{name}_"


def topic_key(domain: int, name: str, type_name: str, type_hash: str) -> str:
    """rmw_zenoh's key of a topic or service (``name`` fully qualified)."""
    return f"{domain}/{fully_qualified(name)[1:]}/{dds_type_name(type_name)}/{type_hash}"


def bridge_key(name: str) -> str:
    """zenoh-plugin-ros2dds' key of a ROS name: the name without its leading slash."""
    return fully_qualified(name)[1:]


def mangle(field: str) -> str:
    """A liveliness-token field: every ``/`` written ``%``; empty is ``%``.

    >>> mangle("/robot1/chatter"), mangle(""), mangle("/")
    ('%robot1%chatter', '%', '%')
    """
    if field in ("", "/"):
        return "%"
    return field.replace("/", "%")


# rmw_zenoh's defaults (qos.cpp): reliable, volatile, keep last 42, durations
# infinite (RMW_DURATION_INFINITE), liveliness automatic. Enum values are
# rmw's: reliability 1 reliable / 2 best effort, durability 1 transient
# local / 2 volatile, history 1 keep last / 2 keep all, liveliness 1 automatic.
INFINITE = (9223372036, 854775807)


@dataclass(frozen=True)
class QoS:
    """A ROS 2 QoS profile (rmw enum values)."""

    reliability: int = 1
    durability: int = 2
    history: int = 1
    depth: int = 42
    deadline: tuple[int, int] = INFINITE
    lifespan: tuple[int, int] = INFINITE
    liveliness: int = 1
    liveliness_lease: tuple[int, int] = INFINITE

    def keyexpr(self) -> str:
        """rmw_zenoh's compact form: only values that differ from its defaults.

        >>> QoS(depth=10).keyexpr()
        '::,10:,:,:,,'
        """
        d = QoS()

        def part(value: object, default: object) -> str:
            return "" if value == default else str(value)

        return ":".join(
            [
                part(self.reliability, d.reliability),
                part(self.durability, d.durability),
                part(self.history, d.history) + "," + part(self.depth, d.depth),
                ",".join(part(v, w) for v, w in zip(self.deadline, d.deadline, strict=True)),
                ",".join(part(v, w) for v, w in zip(self.lifespan, d.lifespan, strict=True)),
                part(self.liveliness, d.liveliness)
                + ","
                + ",".join(
                    part(v, w)
                    for v, w in zip(self.liveliness_lease, d.liveliness_lease, strict=True)
                ),
            ]
        )


@dataclass(frozen=True)
class NodeName:
    """Where a node lives: domain, Zenoh session id, node id, namespace, name, enclave."""

    domain: int
    zid: str
    nid: int
    name: str
    namespace: str = ""
    enclave: str = ""

    def token(self) -> str:
        """The node's liveliness token (kind ``NN``)."""
        return "/".join(
            [
                ADMIN_SPACE,
                str(self.domain),
                self.zid,
                str(self.nid),
                str(self.nid),
                "NN",
                mangle(self.enclave),
                mangle(self.namespace),
                mangle(self.name),
            ]
        )

    def entity_token(
        self,
        eid: int,
        kind: EntityKind,
        name: str,
        type_name: str,
        type_hash: str,
        qos: QoS,
    ) -> str:
        """The liveliness token of an entity of this node (``name`` resolved in its namespace)."""
        full = fully_qualified(name, self.namespace or "/")
        return "/".join(
            [
                ADMIN_SPACE,
                str(self.domain),
                self.zid,
                str(self.nid),
                str(eid),
                kind,
                mangle(self.enclave),
                mangle(self.namespace),
                mangle(self.name),
                mangle(full),
                dds_type_name(type_name),
                type_hash,
                qos.keyexpr(),
            ]
        )


ActionPart = Literal["send_goal", "cancel_goal", "get_result", "feedback", "status"]
ACTION_SERVICES: tuple[ActionPart, ...] = ("send_goal", "cancel_goal", "get_result")
ACTION_TOPICS: tuple[ActionPart, ...] = ("feedback", "status")


def action_part_name(action: str, part: ActionPart) -> str:
    """The ROS name of one of an action's services or topics (``<action>/_action/<part>``)."""
    return f"{fully_qualified(action)}/_action/{part}"

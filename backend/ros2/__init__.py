"""The ROS 2 wire format on Zenoh, pure (no Zenoh import, no I/O but reading
definition files): rmw_zenoh's key expressions, liveliness tokens and
attachments, zenoh-plugin-ros2dds' keys, CDR and RIHS01 type hashes through
rosbags' type stores. docs/ros2.md."""

from backend.ros2.attachment import Attachment, AttachmentError, gid_for
from backend.ros2.interfaces import (
    DEFAULT_STORE,
    STORES,
    ActionTypes,
    InterfaceError,
    Interfaces,
    MessageData,
    ServiceTypes,
    Store,
)
from backend.ros2.names import (
    ACTION_SERVICES,
    ACTION_TOPICS,
    NodeName,
    QoS,
    RosNameError,
    action_part_name,
    bridge_key,
    dds_type_name,
    fully_qualified,
    mangle,
    topic_key,
)

__all__ = [
    "ACTION_SERVICES",
    "ACTION_TOPICS",
    "DEFAULT_STORE",
    "STORES",
    "ActionTypes",
    "Attachment",
    "AttachmentError",
    "InterfaceError",
    "Interfaces",
    "MessageData",
    "NodeName",
    "QoS",
    "RosNameError",
    "ServiceTypes",
    "Store",
    "action_part_name",
    "bridge_key",
    "dds_type_name",
    "fully_qualified",
    "gid_for",
    "mangle",
    "topic_key",
]

"""Zenoh sessions for rtm and the hand-over of Zenoh callbacks to asyncio;
rmw_zenoh entities (nodes, publishers, service and action clients) on top of
the pure wire format of :mod:`backend.ros2`. Only the Zenoh transport of the
task servers and the ROS 2 parts import it. docs/ros2.md."""

from backend.zenohnet.session import (
    SessionSpec,
    ZenohConfigError,
    make_config,
    open_session,
    query,
    to_loop,
)

__all__ = ["SessionSpec", "ZenohConfigError", "make_config", "open_session", "query", "to_loop"]

"""The PN Task Server (paper IV.B): a websocket server that runs declared
primitive actions as operating-system commands, its versioned protocol and
the executor's client. Protocol: docs/taskserver-protocol.md."""

from backend.taskserver.client import TaskServerClient, TaskServerUnreachable
from backend.taskserver.config import (
    ActionSpec,
    ConfigError,
    ParamSpec,
    ServerSpec,
    TaskConfig,
    build_argv,
    load_config,
    parse_config,
)
from backend.taskserver.protocol import PROTOCOL_VERSION, ProtocolError, encode, parse_message
from backend.taskserver.runner import ActionRun, RunResult
from backend.taskserver.server import TaskServer

__all__ = [
    "PROTOCOL_VERSION",
    "ActionRun",
    "ActionSpec",
    "ConfigError",
    "ParamSpec",
    "ProtocolError",
    "RunResult",
    "ServerSpec",
    "TaskConfig",
    "TaskServer",
    "TaskServerClient",
    "TaskServerUnreachable",
    "build_argv",
    "encode",
    "load_config",
    "parse_config",
    "parse_message",
]

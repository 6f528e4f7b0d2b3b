"""What the service benchmarks share: ``rtm serve`` started for them.

``bench_service.py`` and ``check_latency.py`` import it from beside them;
the process is started, waited for and stopped by :mod:`backend.launch`.
"""

from __future__ import annotations

import os
from pathlib import Path

from backend import launch

ENV = {"RTM_WS_HEARTBEAT_S": "5", "RTM_WS_MAX_PER_CLIENT": "1000"}
"""Heartbeats rarely (they are not what is measured) and room for the
fan-out's clients, which all come from 127.0.0.1."""


def serve(tmp: Path, *args: str) -> launch.Service:
    """``rtm serve --no-robot`` on a fresh data directory in ``tmp``, with no
    local processes and the bench environment, ready; ``args`` are further
    options (``--no-task-servers``). Stop it with ``stop()`` or ``with``."""
    local = tmp / "local.toml"
    local.write_text("", encoding="utf-8")
    return launch.serve(
        tmp / "data",
        args=["--local", str(local), "--no-robot", *args],
        env={**os.environ, **ENV},
    )

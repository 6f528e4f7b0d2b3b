"""Service settings: defaults, then a TOML config file, then environment
variables (RTM_*), then command-line flags; the later source wins."""

from __future__ import annotations

import os
import tomllib
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from pydantic import JsonValue

from backend.petri.errors import NetError
from backend.taskserver.config import is_loopback_host, token_weakness

REPO_ROOT = Path(__file__).resolve().parents[2]


@dataclass
class Settings:
    host: str = "127.0.0.1"
    port: int = 8000
    data: Path = field(default_factory=lambda: Path("data"))
    examples: Path = field(default_factory=lambda: REPO_ROOT / "nets" / "examples")
    frontend: Path = field(default_factory=lambda: REPO_ROOT / "frontend")
    api_token: str | None = None
    cors_origins: tuple[str, ...] = ()
    # Further names the service answers to (a reverse proxy's, the machine's
    # DNS name): besides loopback names and ``host`` (docs/security.md).
    allowed_hosts: tuple[str, ...] = ()
    max_body_bytes: int = 8 * 1024 * 1024
    locations: Path | None = None
    local_processes: Path | None = field(
        default_factory=lambda: REPO_ROOT / "nets" / "examples" / "local.toml"
    )
    start_task_servers: bool = True
    viser_port: int = 8080
    start_robot: bool = True
    ws_heartbeat_s: float = 5.0
    # Work limits (docs/security.md): analysis processes at once (0: one per
    # core) and the memory of each (MiB; None: a quarter of the RAM; 0: none).
    analysis_workers: int = 0
    analysis_memory_mb: int | None = None
    # websockets open at once, in all and per client address; a client that
    # takes longer than ws_send_timeout_s to take a message is dropped
    ws_max_connections: int = 256
    ws_max_per_client: int = 32
    ws_send_timeout_s: float = 10.0
    # ROS 2 topics out (/rtm/records, /rtm/marking) over Zenoh; off when None
    ros2_domain: int | None = None
    zenoh_connect: str | None = None
    zenoh_config: Path | None = None
    ros2_style: str = "rmw_zenoh"  # or "bridge": zenoh-bridge-ros2dds' keys

    @property
    def loopback(self) -> bool:
        """Whether only this machine can reach the service."""
        return is_loopback_host(self.host)

    def public(self) -> dict[str, JsonValue]:
        """The settings as JSON (printed at start), the API token hidden."""
        out: dict[str, JsonValue] = {
            k: str(v) if isinstance(v, Path) else list(v) if isinstance(v, tuple) else v
            for k, v in asdict(self).items()
        }
        out["api_token"] = "(set)" if self.api_token else None
        return out


def _coerce(name: str, value: Any, default: Any) -> Any:
    try:
        if name == "ros2_domain":
            if value in (None, ""):
                return None
            v = int(value)
            if not 0 <= v <= 232:
                raise ValueError("not a ROS domain id (0..232)")
            return v
        if name == "ros2_style":
            if value not in ("rmw_zenoh", "bridge"):
                raise ValueError("not a ROS 2 key style (rmw_zenoh or bridge)")
            return value
        if name in ("data", "examples", "frontend", "locations", "local_processes", "zenoh_config"):
            return None if value in (None, "") else Path(value)
        if name in ("port", "viser_port"):
            v = int(value)
            if not 0 <= v <= 65535:  # bind() would raise OverflowError
                raise ValueError("not a TCP port (0..65535)")
            return v
        if name in ("max_body_bytes", "ws_max_connections", "ws_max_per_client"):
            v = int(value)
            if v < 1:
                raise ValueError("must be at least 1")
            return v
        if name in ("analysis_workers", "analysis_memory_mb"):
            if name == "analysis_memory_mb" and value in (None, ""):
                return None
            v = int(value)
            if v < 0:
                raise ValueError("must be 0 or more")
            return v
        if name == "ws_send_timeout_s":
            v = float(value)
            if not 0.01 <= v <= 3600:
                raise ValueError("must be between 0.01 and 3600 s")
            return v
        if name == "ws_heartbeat_s":
            v = float(value)
            if not 0.01 <= v <= 3600:
                raise ValueError
            return v
        if name in ("start_task_servers", "start_robot"):
            if isinstance(value, str):
                return value.strip().lower() in ("1", "true", "yes", "on")
            return bool(value)
        if name in ("cors_origins", "allowed_hosts"):
            if isinstance(value, str):
                return tuple(v.strip() for v in value.split(",") if v.strip())
            return tuple(value)
        return None if value is None else str(value)
    except (TypeError, ValueError) as err:
        why = (
            f": {err}" if any(w in str(err) for w in ("TCP port", "domain id", "key style")) else ""
        )
        raise NetError(f"setting {name}", f"bad value {value!r}{why}") from None


def load_settings(
    config: Path | None = None, env: dict[str, str] | None = None, **flags: Any
) -> Settings:
    env = dict(os.environ if env is None else env)
    s = Settings()
    names = {f.name: f for f in fields(Settings)}
    config = config or (Path(env["RTM_CONFIG"]) if env.get("RTM_CONFIG") else None)
    if config is not None:
        try:
            data = tomllib.loads(Path(config).read_text(encoding="utf-8"))
        except (OSError, tomllib.TOMLDecodeError) as err:
            raise NetError(str(config), f"cannot read the config file: {err}") from None
        for key, value in data.get("rtm", data).items():
            if key not in names:
                raise NetError(f"{config}: {key}", "unknown setting")
            setattr(s, key, _coerce(key, value, getattr(s, key)))
    for key in names:
        value = env.get(f"RTM_{key.upper()}")
        if value is not None:
            setattr(s, key, _coerce(key, value, getattr(s, key)))
    for key, value in flags.items():
        if value is not None:
            if key not in names:
                raise NetError(f"flag {key}", "unknown setting")
            setattr(s, key, _coerce(key, value, getattr(s, key)))
    if (s.ros2_domain is None) != (s.zenoh_connect is None):
        raise NetError(
            "ros2_domain" if s.ros2_domain is None else "zenoh_connect",
            "ROS 2 topics need both --ros2-domain D and --zenoh-connect LOCATOR",
        )
    # Off loopback without a token, ``rtm serve`` generates one (printed once).
    if s.api_token is not None and (weak := token_weakness(s.api_token)):
        raise NetError("api_token", f"the API token (--api-token or RTM_API_TOKEN) {weak}")
    return s

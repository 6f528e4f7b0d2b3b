"""Zenoh sessions for rtm, and the hand-over of Zenoh callbacks to asyncio.

zenoh-python has no asyncio API: subscriber, queryable, reply and
liveliness callbacks run on Zenoh's own threads. Everything they carry is
handed to the event loop with ``loop.call_soon_threadsafe`` and handled
there, so no rtm state is ever touched from a Zenoh thread.

A session is described by :class:`SessionSpec`: ``client`` mode connects
to a router (``zenohd``, ``rmw_zenohd`` or ``rtm zenoh-router``), ``peer``
mode listens on explicit endpoints (and may connect to others), ``router``
mode routes between clients. Multicast scouting is always off (explicit
endpoints only, as rmw_zenoh does by default). A Zenoh configuration file
(JSON5) may add TLS/mTLS, access control or anything else Zenoh reads;
the explicit settings are applied on top of it.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal, Protocol, TypeVar

from pydantic import JsonValue

if TYPE_CHECKING:  # zenoh is imported where a session is opened (it is slow to import)
    import zenoh

Mode = Literal["client", "peer", "router"]
T = TypeVar("T")


class Declared(Protocol):
    """A Zenoh entity that lives until undeclared (subscriber, queryable,
    publisher, liveliness token)."""

    def undeclare(self) -> None: ...


class ZenohConfigError(ValueError):
    """A session setting Zenoh refused (names the setting)."""


@dataclass(frozen=True)
class SessionSpec:
    """How to open one Zenoh session."""

    mode: Mode = "client"
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    config_file: str | None = None
    connect_timeout_s: float = 3.0
    # Transport lease: a peer whose link went silent is dropped after it and
    # its liveliness tokens are deleted (kill -9 closes the socket, so that
    # is seen at once; the lease bounds a frozen or cut-off peer).
    lease_s: float = 3.0
    # More Zenoh settings, key path -> JSON value, applied last.
    extra: dict[str, JsonValue] = field(default_factory=dict)

    def describe(self) -> str:
        ends = [*self.listen, *self.connect]
        return f"zenoh {self.mode} " + (", ".join(ends) if ends else "(no endpoint)")


def make_config(spec: SessionSpec) -> zenoh.Config:
    """The ``zenoh.Config`` of ``spec``; raise ZenohConfigError naming the setting."""
    import zenoh

    if spec.config_file is not None:
        path = Path(spec.config_file)
        if not path.is_file():
            raise ZenohConfigError(f"zenoh config {path}: no such file")
        try:
            config = zenoh.Config.from_file(str(path))
        except Exception as err:  # zenoh raises ZError with the parser's message
            raise ZenohConfigError(f"zenoh config {path}: {err}") from None
    else:
        config = zenoh.Config()
    settings: dict[str, JsonValue] = {
        "mode": spec.mode,
        "scouting/multicast/enabled": False,
        "transport/link/tx/lease": int(spec.lease_s * 1000),
        "transport/link/tx/keep_alive": 4,
    }
    if spec.connect:
        settings["connect/endpoints"] = list(spec.connect)
        timeout_ms = int(spec.connect_timeout_s * 1000)
        settings["connect/timeout_ms"] = {spec.mode: timeout_ms}
        settings["connect/exit_on_failure"] = {spec.mode: True}
    if spec.listen:
        settings["listen/endpoints"] = list(spec.listen)
    settings.update(spec.extra)
    for key, value in settings.items():
        try:
            config.insert_json5(key, json.dumps(value))
        except Exception as err:
            raise ZenohConfigError(f"zenoh setting {key} = {value!r}: {err}") from None
    return config


def open_session(spec: SessionSpec) -> zenoh.Session:
    """Open a session (blocking: call it in a thread from asyncio code).

    Raises:
        ZenohConfigError: a bad setting or file.
        ConnectionError: no endpoint could be reached or listened on.
    """
    import zenoh

    config = make_config(spec)
    try:
        return zenoh.open(config)
    except zenoh.ZError as err:
        raise ConnectionError(f"{spec.describe()}: {err}") from None


def to_loop(loop: asyncio.AbstractEventLoop, handler: Callable[[T], None]) -> Callable[[T], None]:
    """A Zenoh callback that runs ``handler(item)`` in ``loop``'s thread.

    Items arriving after the loop closed are dropped (a session can outlive
    the loop by a few callbacks while it closes).
    """

    def callback(item: T) -> None:
        try:
            loop.call_soon_threadsafe(handler, item)
        except RuntimeError:  # loop closed
            return

    return callback


async def query(
    session: zenoh.Session,
    key: str,
    payload: bytes,
    *,
    attachment: bytes | None = None,
    timeout_s: float = 3.0,
) -> tuple[bytes, bytes | None]:
    """One Zenoh query, awaited: the first reply's payload and attachment.

    Raises:
        TimeoutError: no queryable answered within ``timeout_s``.
        ConnectionError: the reply was an error reply.
    """
    import zenoh

    loop = asyncio.get_running_loop()
    done: asyncio.Future[tuple[bytes, bytes | None]] = loop.create_future()

    def settle(outcome: tuple[bytes, bytes | None] | BaseException) -> None:
        if done.done():
            return
        if isinstance(outcome, BaseException):
            done.set_exception(outcome)
        else:
            done.set_result(outcome)

    def on_reply(reply: zenoh.Reply) -> None:
        ok = reply.ok
        if ok is not None:
            att = ok.attachment.to_bytes() if ok.attachment is not None else None
            outcome: tuple[bytes, bytes | None] | BaseException = (ok.payload.to_bytes(), att)
        else:
            outcome = ConnectionError(f"{key}: error reply {reply.err.payload.to_bytes()!r}")
        try:
            loop.call_soon_threadsafe(settle, outcome)
        except RuntimeError:
            return

    def on_end() -> None:
        try:
            loop.call_soon_threadsafe(settle, TimeoutError(f"{key}: no reply in {timeout_s:g} s"))
        except RuntimeError:
            return

    session.get(
        key,
        zenoh.handlers.Callback(on_reply, on_end),
        payload=payload,
        attachment=attachment,
        timeout=timeout_s,
    )
    return await done

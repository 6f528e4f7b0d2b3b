"""ROS 2 entities on a Zenoh session, in rmw_zenoh's wire format.

A :class:`RmwNode` declares the node's liveliness token; its publishers put
CDR payloads with the 33-byte attachment on the topic's key and declare
their ``MP`` tokens; its service clients query the service's key with the
attachment and declare ``SC`` tokens (rmw_zenoh ``docs/design.md``; the
strings and bytes come from :mod:`backend.ros2`). With ``style="bridge"``
the same entities use zenoh-plugin-ros2dds' keys (the ROS name without its
leading slash), no attachment and no rmw_zenoh tokens: the bridge does the
DDS side.

Publishing and declaring are non-blocking calls, safe from the event loop;
replies are awaited through :func:`backend.zenohnet.session.query`.
"""

from __future__ import annotations

import contextlib
import itertools
import time
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Literal

from pydantic import JsonValue

from backend.ros2 import (
    Attachment,
    Interfaces,
    MessageData,
    NodeName,
    QoS,
    bridge_key,
    fully_qualified,
    gid_for,
    topic_key,
)
from backend.zenohnet.session import Declared, query

if TYPE_CHECKING:
    import zenoh

Style = Literal["rmw_zenoh", "bridge"]
SampleCallback = Callable[[MessageData, bytes | None], None]
"""Called on a Zenoh thread with a decoded sample and its attachment bytes."""


class RmwNode:
    """One ROS 2 node of rtm on an open Zenoh session."""

    def __init__(
        self,
        session: zenoh.Session,
        interfaces: Interfaces,
        *,
        domain: int,
        name: str,
        namespace: str = "",
        style: Style = "rmw_zenoh",
    ) -> None:
        self.session = session
        self.interfaces = interfaces
        self.style = style
        self.node = NodeName(domain, str(session.zid()), 0, name, namespace)
        self._ids = itertools.count(10)  # rmw_zenoh numbers a node's entities from 10
        self._declared: list[Declared] = []
        self._clients: dict[tuple[str, str], RmwServiceClient] = {}
        self._subscriptions: dict[tuple[str, str], RmwSubscription] = {}
        if style == "rmw_zenoh":
            self._declared.append(session.liveliness().declare_token(self.node.token()))

    def _key(self, name: str, type_name: str) -> str:
        full = fully_qualified(name, self.node.namespace or "/")
        if self.style == "bridge":
            return bridge_key(full)
        return topic_key(self.node.domain, full, type_name, self.interfaces.type_hash(type_name))

    def _token(self, kind: str, name: str, type_name: str, qos: QoS) -> tuple[str, bytes]:
        eid = next(self._ids)
        token = self.node.entity_token(
            eid, kind, name, type_name, self.interfaces.type_hash(type_name), qos
        )
        if self.style == "rmw_zenoh":
            self._declared.append(self.session.liveliness().declare_token(token))
        return token, gid_for(token)

    def publisher(self, topic: str, type_name: str, qos: QoS | None = None) -> RmwPublisher:
        qos = qos or QoS(depth=10)
        key = self._key(topic, type_name)
        _, gid = (
            self._token("MP", topic, type_name, qos) if self.style == "rmw_zenoh" else ("", b"")
        )
        publisher = RmwPublisher(self, key, type_name, gid)
        self._declared.append(publisher.zenoh)
        return publisher

    def service_client(self, service: str, type_name: str) -> RmwServiceClient:
        """The client of ``service`` (a service type ``pkg/srv/X`` or an action's part).

        One per service and type for the node's life: one ``SC`` token, one GID.
        """
        cached = self._clients.get((service, type_name))
        if cached is not None:
            return cached
        key = self._key(service, type_name)
        gid = b""
        if self.style == "rmw_zenoh":
            _, gid = self._token("SC", service, type_name, QoS(depth=10))
        types = self.interfaces.service(type_name)
        client = RmwServiceClient(self, key, types.request, types.response, gid)
        self._clients[(service, type_name)] = client
        return client

    def subscription(self, topic: str, type_name: str) -> RmwSubscription:
        """The node's one subscription to ``topic`` (callbacks are added to it)."""
        cached = self._subscriptions.get((topic, type_name))
        if cached is None:
            cached = RmwSubscription(self, self._key(topic, type_name), type_name)
            if self.style == "rmw_zenoh":
                self._token("MS", topic, type_name, QoS(depth=10))
            self._declared.append(cached.zenoh)
            self._subscriptions[(topic, type_name)] = cached
        return cached

    def close(self) -> None:
        for entity in reversed(self._declared):
            with contextlib.suppress(Exception):
                entity.undeclare()
        self._declared = []


class RmwPublisher:
    """Puts messages of one type on one topic (sequence numbers from 1)."""

    def __init__(self, node: RmwNode, key: str, type_name: str, gid: bytes) -> None:
        self.node = node
        self.key = key
        self.type_name = type_name
        self.gid = gid
        self.sequence = 0
        self.zenoh = node.session.declare_publisher(key)

    def publish(self, value: Mapping[str, JsonValue]) -> None:
        payload = self.node.interfaces.encode(self.type_name, value)
        self.sequence += 1
        attachment = None
        if self.node.style == "rmw_zenoh":
            attachment = Attachment(self.sequence, time.time_ns(), self.gid).encode()
        self.zenoh.put(payload, attachment=attachment)


class RmwSubscription:
    """One Zenoh subscriber fanning decoded samples out to callbacks.

    Callbacks run on a Zenoh thread with ``(value, attachment_bytes)``.
    """

    def __init__(self, node: RmwNode, key: str, type_name: str) -> None:
        self.node = node
        self.type_name = type_name
        self.callbacks: list[SampleCallback] = []
        self.zenoh = node.session.declare_subscriber(key, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        try:
            value = self.node.interfaces.decode(self.type_name, sample.payload.to_bytes())
        except ValueError:
            return  # not a sample of this type: dropped, as a ROS subscriber would
        att = sample.attachment.to_bytes() if sample.attachment is not None else None
        for callback in list(self.callbacks):
            callback(value, att)

    def add(self, callback: SampleCallback) -> None:
        self.callbacks.append(callback)

    def remove(self, callback: SampleCallback) -> None:
        with contextlib.suppress(ValueError):
            self.callbacks.remove(callback)


class RmwServiceClient:
    """Calls one service; each call is one query carrying the attachment."""

    def __init__(self, node: RmwNode, key: str, request: str, response: str, gid: bytes) -> None:
        self.node = node
        self.key = key
        self.request = request
        self.response = response
        self.gid = gid
        self.sequence = 0

    async def call(self, value: Mapping[str, JsonValue], timeout_s: float = 10.0) -> MessageData:
        """Send the request; return the decoded response.

        Raises:
            TimeoutError: no server answered within ``timeout_s``.
            ConnectionError: the server answered with an error reply.
        """
        payload = self.node.interfaces.encode(self.request, value)
        self.sequence += 1
        attachment = None
        if self.node.style == "rmw_zenoh":
            attachment = Attachment(self.sequence, time.time_ns(), self.gid).encode()
        raw, _ = await query(
            self.node.session, self.key, payload, attachment=attachment, timeout_s=timeout_s
        )
        return self.node.interfaces.decode(self.response, raw)

"""Runs a ROS 2 action or service as a primitive action (``kind = "ros2_action"``).

An action follows the ROS 2 action protocol (design.ros2.org, "Actions";
``action_msgs``): ``send_goal`` with a fresh goal id (UUID), ``feedback``
messages of that goal reported as events and progress while it runs,
``get_result`` whose status ends the primitive action (SUCCEEDED 4 ->
success, ABORTED 6 -> failure, CANCELED 5 -> cancelled), and
``cancel_goal`` when the task server cancels it (the executor stopped the
run or gave the request up). A rejected goal is a failure. A service is one
call; its response is a success unless ``success_field`` names a false
bool. The timeout of the action spec bounds the whole call (error).

The ROS side is reached over Zenoh, in rmw_zenoh's format or through
zenoh-bridge-ros2dds (:mod:`backend.zenohnet.rmw`). One session and one
node (``rtm_task_server``) per distinct target are opened on first use and
kept for the server's life. Same interface as
:class:`~backend.taskserver.runner.ActionRun`: ``run``, ``cancel``,
``suspend``/``resume`` (not supported: False).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from pydantic import JsonValue

from backend.ros2 import InterfaceError, Interfaces, MessageData, action_part_name
from backend.taskserver.config import ActionSpec
from backend.taskserver.ros2_spec import Ros2Target, fill
from backend.taskserver.runner import RunResult

if TYPE_CHECKING:  # Zenoh is imported when the first ROS 2 action runs
    from backend.zenohnet.rmw import RmwNode, RmwServiceClient

SUCCEEDED, CANCELED, ABORTED = 4, 5, 6
_STATUS = {SUCCEEDED: "success", CANCELED: "cancelled", ABORTED: "failure"}


class Ros2Connections:
    """The Zenoh sessions and ROS 2 nodes of one task server, by target."""

    def __init__(self, config_dir: str) -> None:
        self.config_dir = config_dir
        self._nodes: dict[tuple[object, ...], RmwNode] = {}
        self._lock = asyncio.Lock()

    async def node(self, target: Ros2Target) -> RmwNode:
        from backend.zenohnet.rmw import RmwNode
        from backend.zenohnet.session import SessionSpec, open_session

        key = (
            tuple(target.connect),
            target.zenoh_config,
            target.style,
            target.domain,
            target.namespace,
            target.store,
            tuple(target.definitions),
        )
        async with self._lock:
            if key not in self._nodes:
                files = [Path(self.config_dir) / p for p in target.definitions]
                interfaces = await asyncio.to_thread(Interfaces, target.store, files)
                spec = SessionSpec(
                    mode="client",
                    connect=tuple(target.connect),
                    config_file=(
                        str(Path(self.config_dir) / target.zenoh_config)
                        if target.zenoh_config
                        else None
                    ),
                )
                session = await asyncio.to_thread(open_session, spec)
                self._nodes[key] = RmwNode(
                    session,
                    interfaces,
                    domain=target.domain,
                    name="rtm_task_server",
                    namespace=target.namespace,
                    style=target.style,
                )
            return self._nodes[key]

    async def prepare(self, specs: list[ActionSpec], log: Callable[[str], None]) -> None:
        """Open the nodes and feedback subscriptions of every ROS 2 action now.

        A ROS action client subscribes to feedback when it is created, long
        before its first goal; a subscription declared just before
        ``send_goal`` could miss the first feedback while its declaration
        travels. A target that cannot be reached yet is opened again at its
        first call.
        """
        for spec in specs:
            if spec.kind != "ros2_action" or spec.ros2 is None:
                continue
            try:
                node = await self.node(spec.ros2)
                types = node.interfaces.action(spec.ros2.type)
                node.subscription(
                    action_part_name(spec.ros2.name, "feedback"), types.feedback_message
                )
            except (ConnectionError, ValueError) as err:
                log(f"action {spec.name}: ROS 2 side not ready ({err}); retried at its first call")

    def run(
        self,
        spec: ActionSpec,
        values: dict[str, JsonValue],
        on_event: Callable[[str], None],
        on_progress: Callable[[float | None, str | None], None],
    ) -> Ros2Run:
        return Ros2Run(self, spec, values, on_event, on_progress)


class Ros2Run:
    """One call of a ROS 2 action or service; ``run`` returns when it ended."""

    def __init__(
        self,
        connections: Ros2Connections,
        spec: ActionSpec,
        values: dict[str, JsonValue],
        on_event: Callable[[str], None],
        on_progress: Callable[[float | None, str | None], None],
    ) -> None:
        assert spec.ros2 is not None
        self.connections = connections
        self.spec = spec
        self.target: Ros2Target = spec.ros2
        self.values = values
        self.on_event = on_event
        self.on_progress = on_progress
        self.goal_id = list(uuid.uuid4().bytes)
        self.cancelled = False
        self._cancel_sent = False
        self._accepted = False
        self._node: RmwNode | None = None
        self._cancel_client: RmwServiceClient | None = None

    async def run(self) -> RunResult:
        t0 = time.monotonic()
        try:
            self._node = await self.connections.node(self.target)
            call = self._action() if self.spec.kind == "ros2_action" else self._service()
            status, message = await asyncio.wait_for(call, self.spec.timeout_s)
        except TimeoutError:
            status, message = "error", f"timed out after {self.spec.timeout_s:g} s"
        except (InterfaceError, ConnectionError, ValueError) as err:
            status, message = "error", f"{self.target.name}: {err}"
        if self.cancelled:
            status, message = "cancelled", "cancelled"
        return RunResult(status, time.monotonic() - t0, message=message)

    async def _service(self) -> tuple[str, str | None]:
        client = self._node.service_client(self.target.name, self.target.type)
        response = await client.call(fill(self.target.goal, self.values), self.spec.timeout_s)
        field = self.target.success_field
        if field is not None and response.get(field) is not True:
            return "failure", json.dumps(response)
        return "success", None

    async def _action(self) -> tuple[str, str | None]:
        node, name = self._node, self.target.name
        types = node.interfaces.action(self.target.type)
        send_goal = node.service_client(action_part_name(name, "send_goal"), types.send_goal.name)
        get_result = node.service_client(
            action_part_name(name, "get_result"), types.get_result.name
        )
        self._cancel_client = node.service_client(
            action_part_name(name, "cancel_goal"), types.cancel_goal.name
        )
        loop = asyncio.get_running_loop()

        def on_feedback(value: MessageData, _attachment: bytes | None) -> None:
            if value.get("goal_id", {}).get("uuid") == self.goal_id:
                loop.call_soon_threadsafe(self._feedback, value.get("feedback", {}))

        feedback = node.subscription(action_part_name(name, "feedback"), types.feedback_message)
        feedback.add(on_feedback)
        try:
            goal_id = {"uuid": self.goal_id}
            goal = fill(self.target.goal, self.values)
            accepted = await send_goal.call({"goal_id": goal_id, "goal": goal}, self.spec.timeout_s)
            if not accepted.get("accepted"):
                return "failure", f"goal rejected by {name}"
            self._accepted = True
            if self.cancelled:  # cancelled while the goal was being sent
                await self._send_cancel()
            result = await get_result.call({"goal_id": goal_id}, self.spec.timeout_s)
        finally:
            feedback.remove(on_feedback)
        code = result.get("status")
        status = _STATUS.get(code, "error")
        return status, None if status == "success" else f"goal status {code}: " + json.dumps(
            result.get("result")
        )

    def _feedback(self, feedback: JsonValue) -> None:
        if self.target.feedback_event:
            self.on_event(self.target.feedback_event)
        self.on_progress(None, json.dumps(feedback)[:1000])

    async def _send_cancel(self) -> None:
        if self._cancel_client is None or self._cancel_sent:
            return
        self._cancel_sent = True
        now = time.time_ns()
        request = {
            "goal_info": {
                "goal_id": {"uuid": self.goal_id},
                "stamp": {"sec": now // 1_000_000_000, "nanosec": now % 1_000_000_000},
            }
        }
        with contextlib.suppress(TimeoutError, ConnectionError):
            await self._cancel_client.call(request, 5.0)

    async def cancel(self) -> None:
        self.cancelled = True
        if self._accepted:  # before that, the server would not know the goal id
            await self._send_cancel()

    def suspend(self) -> bool:
        return False

    def resume(self) -> bool:
        return False

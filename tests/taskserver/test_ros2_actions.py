"""ROS 2 actions and services as primitive actions, against a fake ROS 2
action server written here from the specs, not from rtm's code: rmw_zenoh's
keys spelled out literally (with the Fibonacci types' published hashes),
CDR packed and unpacked by hand (XCDR1 little endian, the 4-byte header),
the ROS 2 action protocol's send_goal / feedback / get_result /
cancel_goal and action_msgs' status codes. A real ``rtm task-server`` runs
the primitive actions; the executor's websocket client drives them to
success, failure and cancel. A service is reached through
zenoh-bridge-ros2dds' keys (the ROS name without its slash)."""

from __future__ import annotations

import asyncio
import json
import struct
import threading
import time
from pathlib import Path

import pytest
import zenoh

from backend.taskserver.client import TaskServerClient
from tests.conftest import zenoh_router

pytestmark = pytest.mark.slow

DOMAIN = 5
BASE = f"{DOMAIN}/fib/_action"
SEND_GOAL = (
    f"{BASE}/send_goal/example_interfaces::action::dds_::Fibonacci_SendGoal_/"
    "RIHS01_d1a57fb2a4afe8c21e34fb10db206f16ce6729b28531141472df92277c55b557"
)
GET_RESULT = (
    f"{BASE}/get_result/example_interfaces::action::dds_::Fibonacci_GetResult_/"
    "RIHS01_1b0de0d5d29dc955d92f546706568428632771db13ec84c15ec1c1a59f424a57"
)
CANCEL_GOAL = (
    f"{BASE}/cancel_goal/action_msgs::srv::dds_::CancelGoal_/"
    "RIHS01_573d8b0a534451d7bc2ac8c5ffde8ac14b8593b7001175d0cd6516dcbeb8689a"
)
FEEDBACK = (
    f"{BASE}/feedback/example_interfaces::action::dds_::Fibonacci_FeedbackMessage_/"
    "RIHS01_c1de71afd52e49a89c53d8262366884185bc0a02f78ce051c4e46b0a7fe59bb2"
)
SET_FLAG = "set_flag"  # the bridge's key of the service /set_flag
HEADER = b"\x00\x01\x00\x00"
SUCCEEDED, CANCELED, ABORTED = 4, 5, 6

FIBONACCI = "int32 order\n---\nint32[] sequence\n---\nint32[] sequence\n"
SET_BOOL = "bool data\n---\nbool success\nstring message\n"


def int32s(values: list[int]) -> bytes:
    return struct.pack(f"<I{len(values)}i", len(values), *values)


def fibonacci(n: int) -> list[int]:
    seq = [0, 1]
    while len(seq) < n + 1:
        seq.append(seq[-1] + seq[-2])
    return seq[: n + 1]


class FakeFibonacciServer:
    """A Fibonacci action server (order >= 0 succeeds after `order` feedbacks,
    -1 aborts, -2 is rejected, 99 runs until cancelled) and a SetBool service."""

    def __init__(self, session) -> None:
        self.session = session
        self.lock = threading.Lock()
        self.goals: dict[bytes, dict] = {}
        self.attachments: list[bytes | None] = []
        self.cancels: list[bytes] = []
        self.flag_attachments: list[bytes | None] = []
        self.feedback = session.declare_publisher(
            FEEDBACK, congestion_control=zenoh.CongestionControl.BLOCK
        )
        self.entities = [
            session.declare_queryable(SEND_GOAL, self.on_send_goal),
            session.declare_queryable(GET_RESULT, self.on_get_result),
            session.declare_queryable(CANCEL_GOAL, self.on_cancel_goal),
            session.declare_queryable(SET_FLAG, self.on_set_flag),
            self.feedback,
        ]

    @staticmethod
    def reply(query, body: bytes) -> None:
        # a service server answers with the request's attachment
        query.reply(query.key_expr, HEADER + body, attachment=query.attachment)
        query.drop()

    def on_send_goal(self, query) -> None:
        data = query.payload.to_bytes()
        assert data[:4] == HEADER
        uuid, (order,) = data[4:20], struct.unpack_from("<i", data, 20)
        att = query.attachment.to_bytes() if query.attachment is not None else None
        accepted = order != -2
        goal = {"order": order, "result": None, "waiting": [], "cancel": threading.Event()}
        with self.lock:
            self.attachments.append(att)
            if accepted:
                self.goals[uuid] = goal
        now = time.time_ns()
        self.reply(query, struct.pack("<?3xiI", accepted, now // 10**9, now % 10**9))
        if accepted:
            threading.Thread(target=self.execute, args=(uuid, goal), daemon=True).start()

    def execute(self, uuid: bytes, goal: dict) -> None:
        order = goal["order"]
        if order == 99:
            goal["cancel"].wait(30)
            status, seq = CANCELED, []
        elif order < 0:
            status, seq = ABORTED, []
        else:
            for k in range(1, order + 1):
                time.sleep(0.05)
                self.feedback.put(HEADER + uuid + int32s(fibonacci(k)))
            time.sleep(0.2)  # feedback and result travel apart: give the last one time
            status, seq = SUCCEEDED, fibonacci(order)
        with self.lock:
            goal["result"] = struct.pack("<b3x", status) + int32s(seq)
            waiting, goal["waiting"] = goal["waiting"], []
        for query in waiting:
            self.reply(query, goal["result"])

    def on_get_result(self, query) -> None:
        uuid = query.payload.to_bytes()[4:20]
        with self.lock:
            goal = self.goals.get(uuid)
            if goal is not None and goal["result"] is None:
                goal["waiting"].append(query)  # answered when the goal ends
                return
        self.reply(query, goal["result"] if goal else struct.pack("<b3x", 0) + int32s([]))

    def on_cancel_goal(self, query) -> None:
        data = query.payload.to_bytes()
        uuid = data[4:20]
        with self.lock:
            self.cancels.append(uuid)
            goal = self.goals.get(uuid)
        if goal is not None:
            goal["cancel"].set()
        # return_code 0 (ERROR_NONE), goals_canceling = [the goal_info asked for]
        self.reply(query, struct.pack("<b3xI", 0, 1 if goal else 0) + (data[4:28] if goal else b""))

    def on_set_flag(self, query) -> None:
        data = query.payload.to_bytes()
        self.flag_attachments.append(
            query.attachment.to_bytes() if query.attachment is not None else None
        )
        on = data[4] == 1
        message = b"flag set\x00" if on else b"refused\x00"
        self.reply(query, struct.pack("<?3xI", on, len(message)) + message)

    def close(self) -> None:
        for entity in self.entities:
            entity.undeclare()


@pytest.fixture(scope="module")
def ros(tmp_path_factory):
    """A router whose session also hosts the fake ROS 2 servers."""
    with zenoh_router() as (session, locator):
        fake = FakeFibonacciServer(session)
        yield locator, fake
        fake.close()


def write_task_file(tmp: Path, router: str, token: str) -> Path:
    defs = tmp / "interfaces"
    (defs / "example_interfaces" / "action").mkdir(parents=True)
    (defs / "std_srvs" / "srv").mkdir(parents=True)
    (defs / "example_interfaces" / "action" / "Fibonacci.action").write_text(FIBONACCI)
    (defs / "std_srvs" / "srv" / "SetBool.srv").write_text(SET_BOOL)
    path = tmp / "ros.toml"
    path.write_text(
        f"""
[server]
name = "ros"
token = "{token}"
heartbeat_s = 0.2
dead_after_missed = 5

[[action]]
name = "fib"
primitive_task = "count"
kind = "ros2_action"
timeout_s = 20
[action.parameters]
order = {{ type = "int", min = -2, max = 99 }}
[action.ros2]
name = "/fib"
type = "example_interfaces/action/Fibonacci"
definitions = ["interfaces/example_interfaces/action/Fibonacci.action"]
connect = ["{router}"]
domain = {DOMAIN}
store = "jazzy"
feedback_event = "fib_step"
goal = {{ order = "{{order}}" }}

[[action]]
name = "flag"
kind = "ros2_service"
timeout_s = 10
[action.parameters]
on = {{ type = "bool" }}
[action.ros2]
name = "/set_flag"
type = "std_srvs/srv/SetBool"
definitions = ["interfaces/std_srvs/srv/SetBool.srv"]
connect = ["{router}"]
style = "bridge"
success_field = "success"
goal = {{ data = "{{on}}" }}
""",
        encoding="utf-8",
    )
    return path


class Recorder:
    def __init__(self) -> None:
        self.events: list[tuple[str, str]] = []
        self.finished: dict[str, tuple[str, str | None]] = {}

    def action_started(self, request_id: str) -> None:
        return None

    def action_event(self, request_id: str, event: str) -> None:
        self.events.append((request_id, event))

    def action_finished(self, request_id, outcome):
        self.finished[request_id] = (outcome.status, outcome.message)


class Req:
    def __init__(self, rid: str, action: str, **parameters) -> None:
        self.request_id, self.action, self.task, self.server = rid, action, "", None
        self.parameters = parameters


def test_ros2_action_and_service_to_success_failure_and_cancel(servers, tools, ros, tmp_path):
    router, fake = ros
    server = servers.start_config("ros", write_task_file(tmp_path, router, tools.TOKEN))
    rec = Recorder()

    async def main():
        client = TaskServerClient("ros", server.url, tools.TOKEN)
        await client.start(rec)
        for rid, order in (("g:ok", 3), ("g:abort", -1), ("g:reject", -2), ("g:hold", 99)):
            await client.submit(Req(rid, "fib", order=order))
        await client.submit(Req("s:on", "flag", on=True))
        await client.submit(Req("s:off", "flag", on=False))
        await asyncio.to_thread(
            tools.wait_until, lambda: len(rec.finished) == 5, 30, "five calls to end"
        )
        await asyncio.to_thread(
            tools.wait_until, lambda: len(fake.goals) == 3, 10, "three accepted goals"
        )
        await client.cancel("g:hold")  # the executor stops: the goal must be cancelled
        await asyncio.to_thread(tools.wait_until, lambda: fake.cancels, 10, "cancel_goal")
        # the task server kept the outcome: asked again, it answers 'cancelled'
        await asyncio.to_thread(
            tools.wait_until,
            lambda: next(iter(g for g in fake.goals.values() if g["order"] == 99))["result"],
            10,
            "the held goal to end",
        )
        await asyncio.sleep(0.3)
        await client.submit(Req("g:hold", "fib", order=99))
        await asyncio.to_thread(tools.wait_until, lambda: "g:hold" in rec.finished, 10, "dup")
        await client.close()

    asyncio.run(main())
    assert rec.finished["g:ok"] == ("success", None)
    # feedback is a topic and the result a service: ROS orders neither against
    # the other, so a late feedback may follow the result and be dropped
    steps = [e for rid, e in rec.events if rid == "g:ok"]
    assert 1 <= len(steps) <= 3 and set(steps) == {"fib_step"}
    status, message = rec.finished["g:abort"]
    assert status == "failure" and "goal status 6" in message
    status, message = rec.finished["g:reject"]
    assert status == "failure" and "goal rejected by /fib" in message
    assert rec.finished["g:hold"] == ("error", "cancelled")  # stored 'cancelled', as reported
    held = next(uuid for uuid, g in fake.goals.items() if g["order"] == 99)
    assert fake.cancels == [held]
    assert rec.finished["s:on"] == ("success", None)
    status, message = rec.finished["s:off"]
    assert status == "failure" and json.loads(message) == {"success": False, "message": "refused"}
    # rmw_zenoh requests carry the 33-byte attachment; the bridge's do not
    assert all(len(a) == 33 and a[16] == 16 for a in fake.attachments)
    assert len({a[17:] for a in fake.attachments}) == 1  # one client GID
    assert fake.flag_attachments == [None, None]


def ros2_action(**overrides) -> dict:
    action = {
        "name": "nav",
        "kind": "ros2_action",
        "parameters": {"x": {"type": "float"}},
        "ros2": {"name": "/navigate", "type": "pkg/action/Go", "goal": {"x": "{x}"}},
    }
    action.update(overrides)
    return action


@pytest.mark.parametrize(
    ("action", "problem"),
    [
        (ros2_action(argv=["x"]), "action[nav].argv: a ROS 2 action or service takes no argv"),
        (
            ros2_action(ros2=None),
            "action[nav].ros2: kind = 'ros2_action' needs an [action.ros2] table",
        ),
        (
            ros2_action(ros2={"name": "/n", "type": "pkg/srv/Go"}),
            "action[nav].ros2: type 'pkg/srv/Go' is not an action type",
        ),
        (
            ros2_action(ros2={"name": "/n", "type": "pkg/action/Go", "goal": {"y": "{y}"}}),
            "ros2.goal uses {y}, which is not a declared parameter",
        ),
        (
            ros2_action(ros2={"name": "/1n", "type": "pkg/action/Go"}),
            "action[nav].ros2.name: ROS name '/1n': token '1n' must match",
        ),
        (
            ros2_action(ros2={"name": "/n", "type": "pkg/action/Go", "definitions": ["no.action"]}),
            "action nav: ros2.definitions: no file no.action",
        ),
        (
            {"name": "c", "argv": ["x"], "ros2": {"name": "/n", "type": "pkg/srv/Go"}},
            'action[c].ros2: [action.ros2] needs kind = "ros2_action" or "ros2_service"',
        ),
    ],
)
def test_bad_ros2_actions_are_refused_naming_the_element(action, problem, tmp_path):
    from backend.taskserver.config import ConfigError, parse_config

    with pytest.raises(ConfigError) as err:
        parse_config(
            {"action": [{k: v for k, v in action.items() if v is not None}]},
            "T.toml",
            str(tmp_path),
        )
    assert problem in str(err.value)

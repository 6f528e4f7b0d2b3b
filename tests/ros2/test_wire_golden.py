"""Golden bytes and keys of the ROS 2 wire format on Zenoh.

Expected values are published ones, not rtm's output: rmw_zenoh's
docs/design.md (the chatter and add_two_ints keys and liveliness tokens),
the CDR bytes of std_msgs/String "hi", rosbags' own RIHS01 of message types
(an independent implementation), Zenoh's serializer for the attachment, and
the Fibonacci action's type hashes as a Jazzy rmw_zenoh graph declares them.
"""

from __future__ import annotations

import doctest
import re

import pytest
import zenoh.ext
from rosbags.typesys import Stores, get_typestore

from backend.ros2 import (
    Attachment,
    AttachmentError,
    InterfaceError,
    Interfaces,
    NodeName,
    QoS,
    RosNameError,
    action_part_name,
    bridge_key,
    fully_qualified,
    topic_key,
)
from backend.ros2 import attachment as attachment_module
from backend.ros2 import interfaces as interfaces_module
from backend.ros2 import names as names_module

STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
ADD_TWO_INTS_HASH = "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a"

# the definitions as the ROS packages ship them (example_interfaces)
ADD_TWO_INTS = "int64 a\nint64 b\n---\nint64 sum\n"
FIBONACCI = (
    "# Goal\nint32 order\n---\n# Result\nint32[] sequence\n---\n# Feedback\nint32[] sequence\n"
)


@pytest.fixture(scope="module")
def library(tmp_path_factory) -> Interfaces:
    root = tmp_path_factory.mktemp("defs") / "example_interfaces"
    (root / "srv").mkdir(parents=True)
    (root / "action").mkdir()
    (root / "srv" / "AddTwoInts.srv").write_text(ADD_TWO_INTS)
    (root / "action" / "Fibonacci.action").write_text(FIBONACCI)
    return Interfaces(
        "jazzy", [root / "srv" / "AddTwoInts.srv", root / "action" / "Fibonacci.action"]
    )


def test_cdr_of_std_msgs_string_hi_has_the_4_byte_header(library):
    data = library.encode("std_msgs/msg/String", {"data": "hi"})
    assert data.hex() == "0001000003000000686900"
    assert library.decode("std_msgs/msg/String", data) == {"data": "hi"}


def test_chatter_topic_key_of_rmw_zenoh(library):
    assert library.type_hash("std_msgs/msg/String") == STRING_HASH
    assert topic_key(0, "/chatter", "std_msgs/msg/String", STRING_HASH) == (
        "0/chatter/std_msgs::msg::dds_::String_/" + STRING_HASH
    )
    assert topic_key(
        0, fully_qualified("chatter", "/robot1"), "std_msgs/msg/String", STRING_HASH
    ) == ("0/robot1/chatter/std_msgs::msg::dds_::String_/" + STRING_HASH)


def test_service_hash_and_key_of_add_two_ints(library):
    assert library.type_hash("example_interfaces/srv/AddTwoInts") == ADD_TWO_INTS_HASH
    assert topic_key(
        2, "/add_two_ints", "example_interfaces/srv/AddTwoInts", ADD_TWO_INTS_HASH
    ) == ("2/add_two_ints/example_interfaces::srv::dds_::AddTwoInts_/" + ADD_TWO_INTS_HASH)


@pytest.mark.parametrize(
    "type_name",
    ["std_msgs/msg/String", "action_msgs/msg/GoalStatusArray", "geometry_msgs/msg/PoseStamped"],
)
def test_message_hashes_equal_rosbags_own_implementation(library, type_name):
    # rosbags hashes messages (not services) by its own code; no char fields here
    assert library.type_hash(type_name) == get_typestore(Stores.ROS2_JAZZY).hash_rihs01(type_name)


def test_fibonacci_action_type_hashes(library):
    fib = library.action("example_interfaces/action/Fibonacci")
    expected = {
        fib.send_goal.name: "d1a57fb2a4afe8c21e34fb10db206f16ce6729b28531141472df92277c55b557",
        fib.get_result.name: "1b0de0d5d29dc955d92f546706568428632771db13ec84c15ec1c1a59f424a57",
        fib.feedback_message: "c1de71afd52e49a89c53d8262366884185bc0a02f78ce051c4e46b0a7fe59bb2",
        fib.cancel_goal.name: "573d8b0a534451d7bc2ac8c5ffde8ac14b8593b7001175d0cd6516dcbeb8689a",
        fib.status: "6c1684b00f177d37438febe6e709fc4e2b0d4248dca4854946f9ed8b30cda83e",
    }
    assert {t: library.type_hash(t) for t in expected} == {
        t: "RIHS01_" + h for t, h in expected.items()
    }
    assert action_part_name("fibonacci", "send_goal") == "/fibonacci/_action/send_goal"
    assert topic_key(
        0,
        action_part_name("fibonacci", "send_goal"),
        fib.send_goal.name,
        "RIHS01_" + expected[fib.send_goal.name],
    ) == (
        "0/fibonacci/_action/send_goal/example_interfaces::action::dds_::Fibonacci_SendGoal_/"
        "RIHS01_d1a57fb2a4afe8c21e34fb10db206f16ce6729b28531141472df92277c55b557"
    )


def test_send_goal_request_cdr_layout(library):
    fib = library.action("example_interfaces/action/Fibonacci")
    data = library.encode(
        fib.send_goal.request, {"goal_id": {"uuid": list(range(16))}, "goal": {"order": 5}}
    )
    # header, 16 uuid bytes, int32 5 (aligned at 16 from the body start)
    assert data.hex() == "00010000" + bytes(range(16)).hex() + "05000000"


def test_liveliness_tokens_of_rmw_zenoh_design():
    talker = NodeName(domain=2, zid="8b20917502ee955ac4476e0266340d5c", nid=0, name="talker")
    assert talker.entity_token(
        10, "MP", "/chatter", "std_msgs/msg/String", STRING_HASH, QoS(depth=7)
    ) == (
        "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/"
        "std_msgs::msg::dds_::String_/" + STRING_HASH + "/::,7:,:,:,,"
    )
    listener = NodeName(domain=2, zid="aac3178e146ba6f1fc6e6a4085e77f21", nid=0, name="listener")
    assert listener.token() == "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
    server = NodeName(2, "f9980ee0495eaafb3e38f0d19e2eae12", 0, "add_two_ints_server")
    assert server.entity_token(
        10,
        "SS",
        "add_two_ints",
        "example_interfaces/srv/AddTwoInts",
        ADD_TWO_INTS_HASH,
        QoS(depth=10),
    ) == (
        "@ros2_lv/2/f9980ee0495eaafb3e38f0d19e2eae12/0/10/SS/%/%/add_two_ints_server/%add_two_ints/"
        "example_interfaces::srv::dds_::AddTwoInts_/" + ADD_TWO_INTS_HASH + "/::,10:,:,:,,"
    )


def test_namespaced_node_mangles_every_slash():
    node = NodeName(domain=0, zid="z", nid=3, name="rtm", namespace="/fleet/a")
    assert node.token() == "@ros2_lv/0/z/3/3/NN/%/%fleet%a/rtm"
    token = node.entity_token(4, "MP", "records", "std_msgs/msg/String", "H", QoS())
    assert token.split("/")[9:] == [
        "%fleet%a%records",
        "std_msgs::msg::dds_::String_",
        "H",
        "::,:,:,:,,",
    ]


def test_attachment_is_zenoh_serializer_layout():
    gid = bytes(range(16))
    ours = Attachment(7, 1_700_000_000_123_456_789, gid).encode()
    theirs = zenoh.ext.z_serialize(
        (zenoh.ext.Int64(7), zenoh.ext.Int64(1_700_000_000_123_456_789), gid)
    ).to_bytes()
    assert len(ours) == 33 and ours == theirs and ours[16] == 16
    assert Attachment.decode(theirs) == Attachment(7, 1_700_000_000_123_456_789, gid)
    with pytest.raises(AttachmentError, match="expected 33"):
        Attachment.decode(ours[:-1])
    with pytest.raises(AttachmentError, match="GID length byte 15"):
        Attachment.decode(ours[:16] + b"\x0f" + ours[17:])


def test_bridge_keys_are_ros_names_without_the_slash():
    assert bridge_key("/navigate_to_pose") == "navigate_to_pose"
    assert bridge_key(action_part_name("/robot1/navigate_to_pose", "send_goal")) == (
        "robot1/navigate_to_pose/_action/send_goal"
    )


@pytest.mark.parametrize("bad", ["", "/a//b", "/1abc", "/a-b", "a/"])
def test_bad_ros_names_are_refused_naming_the_token(bad):
    with pytest.raises(RosNameError):
        fully_qualified(bad)


def test_bad_values_name_the_field(library):
    with pytest.raises(InterfaceError, match=r"std_msgs/msg/String\.nope: .* no such field"):
        library.encode("std_msgs/msg/String", {"nope": 1})
    with pytest.raises(InterfaceError, match=r"\.goal\.order: expected a number"):
        library.encode(
            "example_interfaces/action/Fibonacci_SendGoal_Request", {"goal": {"order": "x"}}
        )
    with pytest.raises(InterfaceError, match="not in the jazzy store"):
        library.type_hash("nav2_msgs/action/NavigateToPose_SendGoal")


def test_definition_files_must_follow_the_package_layout(tmp_path):
    bad = tmp_path / "Thing.srv"
    bad.write_text(ADD_TWO_INTS)
    with pytest.raises(InterfaceError, match=re.escape("<package>/<msg|srv|action>/<Name>")):
        Interfaces("jazzy", [bad])
    (tmp_path / "pkg" / "srv").mkdir(parents=True)
    two = tmp_path / "pkg" / "srv" / "Two.srv"
    two.write_text("int64 a\n")
    with pytest.raises(InterfaceError, match="expected 2 parts"):
        Interfaces("jazzy", [two])


@pytest.mark.parametrize("module", [names_module, attachment_module, interfaces_module])
def test_doctests(module):
    assert doctest.testmod(module).failed == 0

"""The location file: parsing, errors naming the element, resolution."""

from __future__ import annotations

from pathlib import Path

import pytest

from backend.executor.locations import load_locations, parse_locations
from backend.petri.errors import NetError
from backend.petri.io import load_net_file

EXEC = Path(__file__).resolve().parents[2] / "nets" / "examples" / "exec"


def test_example_location_file_covers_the_example_net():
    loc = load_locations(EXEC / "locations.toml")
    doc = load_net_file(EXEC / "pick_place.json")
    loc.check(doc)
    assert loc.server_for("grasp", "grasp_object") == "arm"
    assert loc.servers["vision"].url == "ws://127.0.0.1:8766"


def test_task_specific_entry_wins_and_declared_location_is_the_fallback():
    loc = parse_locations(
        {
            "servers": {
                "a": {"url": "ws://h:1", "token": "t"},
                "b": {"url": "ws://h:2", "token": "t"},
            },
            "actions": {"move": "a", "p2/move": "b"},
        }
    )
    assert loc.server_for("p1", "move") == "a"
    assert loc.server_for("p2", "move") == "b"
    assert loc.server_for("p3", "other", "b") == "b"
    assert loc.server_for("p3", "other") is None


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"servers": {"a": {"url": "http://x", "token": "t"}}}, "servers.a.url: must be a ws://"),
        ({"servers": {"a": {"url": "ws://x"}}}, "servers.a.token: a non-empty token"),
        (
            {"servers": {"a": {"url": "ws://x", "token": "t", "port": 3}}},
            "servers.a.port: unknown key",
        ),
        ({"actions": {"move": "nowhere"}}, "actions.move: server 'nowhere' is not declared"),
        ({"extra": {}}, "extra: unknown section"),
        (
            {"servers": {"a": {"url": "ws://x", "token_env": "RTM_TEST_UNSET_VAR_X"}}},
            "environment variable RTM_TEST_UNSET_VAR_X unset",
        ),
    ],
)
def test_bad_location_files_name_the_element(data, message):
    with pytest.raises(NetError, match=message.replace(".", r"\.").replace("(", r"\(")):
        parse_locations(data, "LOC.toml")


def test_check_names_the_action_without_server(tmp_path):
    doc = load_net_file(EXEC / "pick_place.json")
    loc = parse_locations(
        {"servers": {"arm": {"url": "ws://x:1", "token": "t"}}, "actions": {"grasp_object": "arm"}}
    )
    with pytest.raises(NetError, match="primitive task locate action locate_blob: no task server"):
        loc.check(doc)
    bad = tmp_path / "LOC.toml"
    bad.write_text("[servers\n")
    with pytest.raises(NetError, match="invalid TOML"):
        load_locations(bad)

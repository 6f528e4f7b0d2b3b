"""The protocol schemas: round trips and errors naming the field."""

from __future__ import annotations

import pytest

from backend.taskserver import protocol as M


@pytest.mark.parametrize(
    "msg",
    [
        M.Hello(version=1, token="t"),
        M.Welcome(
            server="s",
            heartbeat_s=0.5,
            dead_after_s=1.5,
            actions=[M.ActionInfo(name="a", task="p")],
        ),
        M.Execute(id="r:1", task="p", action="a", parameters={"x": 1.5}),
        M.Cancel(id="r:1"),
        M.Suspend(id="r:1"),
        M.Resume(id="r:1"),
        M.Heartbeat(),
        M.Started(id="r:1"),
        M.EventMsg(id="r:1", event="e"),
        M.Progress(id="r:1", fraction=0.5),
        M.Finished(id="r:1", status="success", duration_s=0.1, cost=2.0),
        M.Ack(id="r:1", op="cancel", ok=True),
        M.Error(code="unknown_action", message="m", id="r:1"),
    ],
)
def test_round_trip(msg):
    assert M.parse_message(M.encode(msg)) == msg


@pytest.mark.parametrize(
    ("frame", "message"),
    [
        ("{", "not JSON"),
        ("[1]", "must be a JSON object"),
        ('{"type": "launch"}', "type"),
        ('{"type": "execute", "action": "a"}', "execute.id: Field required"),
        ('{"type": "finished", "id": "x", "status": "meh", "duration_s": 1}', "finished.status"),
        (
            '{"type": "execute", "id": "x", "action": "a", "shell": "ls"}',
            "execute.shell: Extra inputs",
        ),
        ('{"type": "hello", "version": "1", "token": "t"}', "hello.version"),
        ('{"type": "hello", "version": 1.0, "token": "t"}', "hello.version"),
        ('{"type": "hello", "version": 1, "token": 7}', "hello.token"),
    ],
)
def test_bad_frames(frame, message):
    with pytest.raises(M.ProtocolError, match=message):
        M.parse_message(frame)

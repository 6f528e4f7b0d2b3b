"""A real task server process on loopback, spoken to by the real client
(and by raw websocket frames for the protocol edge cases). One server
process, declaring every action these tests need, serves the whole module;
per-test files are passed as declared ``str`` parameters."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path
from types import SimpleNamespace

import pytest
from websockets.asyncio.client import connect

from backend.taskserver.client import TaskServerClient, TaskServerUnreachable

PATH = {"type": "str"}
SPEED = {"type": "float", "min": 0, "max": 1}


def shared_actions(act):
    return [
        {
            "name": "move",
            "primitive_task": "move",
            "argv": act(
                "--events", "started_moving,arrived", "--status", "success", "--cost", "{speed}"
            ),
            "status_from": "json_lines",
            "parameters": {"speed": {**SPEED, "default": 0.5}},
        },
        {
            "name": "fails",
            "argv": act("--exit", "1"),
            "exit_codes": {"0": "success", "1": "failure"},
        },
        {"name": "odd_exit", "argv": act("--exit", "7")},
        {"name": "silent", "argv": act(), "status_from": "json_lines"},
        {"name": "both", "argv": act("--status", "error", "--exit", "0"), "status_from": "both"},
        {"name": "noop", "argv": ["true"]},
        {
            "name": "logged_move",
            "primitive_task": "move",
            "argv": act("--log", "{log}", "--speed", "{speed}"),
            "parameters": {"speed": SPEED, "log": PATH},
        },
        {
            "name": "meet",
            "argv": act("--touch", "{mine}", "--wait-file", "{other}"),
            "timeout_s": 20,
            "parameters": {"mine": PATH, "other": PATH},
        },
        {
            "name": "once",
            "argv": act("--log", "{log}", "--sleep", "0.3"),
            "parameters": {"log": PATH},
        },
        {
            "name": "hang_kill",
            "argv": act("--hang", "--ignore-term", "--spawn-child", "{child}"),
            "timeout_s": 0.5,
            "kill_grace_s": 0.2,
            "parameters": {"child": PATH},
        },
        {"name": "hang", "argv": act("--log", "{log}", "--hang"), "parameters": {"log": PATH}},
        {
            "name": "slow",
            "argv": act("--log", "{log}", "--sleep", "0.5"),
            "suspendable": True,
            "parameters": {"log": PATH},
        },
        {"name": "plain", "argv": act("--sleep", "0.2")},
    ]


@pytest.fixture(scope="module")
def arm(module_servers, tools):
    return module_servers.start("arm", shared_actions(tools.act))


class Recorder:
    """An ActionListener that keeps every report."""

    def __init__(self) -> None:
        self.started: list[str] = []
        self.events: list[tuple[str, str]] = []
        self.finished: dict[str, tuple] = {}
        self.changed = asyncio.Event()

    def action_started(self, rid):
        self.started.append(rid)
        self.changed.set()

    def action_event(self, rid, event):
        self.events.append((rid, event))
        self.changed.set()

    def action_finished(self, rid, outcome):
        self.finished[rid] = (outcome.status, outcome.cost, outcome.message)
        self.changed.set()

    async def wait(self, predicate, timeout_s=20.0):
        async def loop():
            while not predicate():
                self.changed.clear()
                await self.changed.wait()

        await asyncio.wait_for(loop(), timeout_s)


def req(rid, action, task="", **parameters):
    return SimpleNamespace(
        request_id=rid, task=task, action=action, server="s", parameters=parameters
    )


async def client_for(server, token):
    rec = Recorder()
    client = TaskServerClient("s", server.url, token, reconnect=False)
    await client.start(rec)
    return client, rec


def test_actions_events_status_cost_and_exit_codes(arm, tools):
    async def main():
        client, rec = await client_for(arm, tools.TOKEN)
        await client.submit(req("t1:r1", "move", "move", speed=0.25))
        for rid, action in [
            ("t1:r2", "fails"),
            ("t1:r3", "odd_exit"),
            ("t1:r4", "silent"),
            ("t1:r5", "both"),
        ]:
            await client.submit(req(rid, action))
        await rec.wait(lambda: len(rec.finished) == 5)
        await client.close()
        return rec

    rec = asyncio.run(main())
    assert [e for r, e in rec.events if r == "t1:r1"] == ["started_moving", "arrived"]
    assert rec.finished["t1:r1"][:2] == ("success", 0.25)
    assert rec.finished["t1:r2"][0] == "failure"
    assert rec.finished["t1:r3"][0] == "error"
    assert "exit code 7 not in exit_codes" in rec.finished["t1:r3"][2]
    assert rec.finished["t1:r4"][0] == "error" and "no status line" in rec.finished["t1:r4"][2]
    assert rec.finished["t1:r5"][0] == "error"  # the JSON status wins over exit code 0
    assert set(rec.started) == {"t1:r1", "t1:r2", "t1:r3", "t1:r4", "t1:r5"}


def test_wrong_token_is_refused(arm):
    async def main():
        with pytest.raises(
            TaskServerUnreachable, match="refused the connection: unauthorized: wrong token"
        ):
            await client_for(arm, "not-the-token")

    asyncio.run(main())


def test_version_mismatch_and_first_message_must_be_hello(arm, tools):
    async def main():
        async with connect(arm.url) as ws:
            await ws.send(json.dumps({"type": "hello", "version": 99, "token": tools.TOKEN}))
            reply = json.loads(await asyncio.wait_for(ws.recv(), 30))
            assert reply["code"] == "version_mismatch" and "version 99" in reply["message"]
        async with connect(arm.url) as ws:
            await ws.send(json.dumps({"type": "execute", "id": "x", "action": "noop"}))
            reply = json.loads(await asyncio.wait_for(ws.recv(), 30))
            assert reply["code"] == "bad_message" and "hello" in reply["message"]

    asyncio.run(main())


def test_undeclared_action_and_bad_parameters_are_refused(arm, tools, tmp_path):
    log = str(tmp_path / "log")

    async def main():
        client, rec = await client_for(arm, tools.TOKEN)
        await client.submit(req("t4:a", "rm_rf"))
        await client.submit(req("t4:b", "logged_move", speed=2.0, log=log))
        await client.submit(req("t4:c", "logged_move", speed="fast", log=log))
        await client.submit(req("t4:d", "logged_move", speed=0.5, log=log, extra=1))
        await client.submit(req("t4:e", "logged_move", log=log))
        await client.submit(req("t4:f", "logged_move", "grasp", speed=0.5, log=log))
        await rec.wait(lambda: len(rec.finished) == 6)
        await client.close()
        return rec

    rec = asyncio.run(main())
    msgs = {rid[3:]: m for rid, (st, _, m) in rec.finished.items() if st == "error"}
    assert msgs["a"] == "unknown_action: action 'rm_rf' is not declared on task server 'arm'"
    assert (
        msgs["b"] == "bad_parameter: action logged_move parameter speed: 2.0 is above the maximum 1"
    )
    assert "must be a number" in msgs["c"]
    assert "parameter extra: not declared" in msgs["d"]
    assert "parameter speed: required" in msgs["e"]
    assert "translates primitive task 'move', not 'grasp'" in msgs["f"]
    assert not Path(log).exists()  # nothing was executed


def test_several_actions_run_concurrently(arm, tools, tmp_path):
    # each waits for the file the other creates: only concurrent runs finish.
    fa, fb = str(tmp_path / "a"), str(tmp_path / "b")

    async def main():
        client, rec = await client_for(arm, tools.TOKEN)
        await client.submit(req("t5:a", "meet", mine=fa, other=fb))
        await client.submit(req("t5:b", "meet", mine=fb, other=fa))
        await rec.wait(lambda: len(rec.finished) == 2)
        await client.close()
        return rec

    rec = asyncio.run(main())
    assert rec.finished["t5:a"][0] == rec.finished["t5:b"][0] == "success"


def test_requests_are_idempotent_by_id(arm, tools, tmp_path):
    log = tmp_path / "log"

    async def main():
        async with connect(arm.url) as ws:
            await ws.send(json.dumps({"type": "hello", "version": 1, "token": tools.TOKEN}))
            assert json.loads(await asyncio.wait_for(ws.recv(), 30))["type"] == "welcome"
            execute = json.dumps(
                {
                    "type": "execute",
                    "id": "t6:same",
                    "action": "once",
                    "parameters": {"log": str(log)},
                }
            )
            await ws.send(execute)
            await ws.send(execute)  # while running
            seen = []
            while not any(m["type"] == "finished" for m in seen):
                m = json.loads(await asyncio.wait_for(ws.recv(), 30))
                if m["type"] != "heartbeat":
                    seen.append(m)
            await ws.send(execute)  # after the end
            while True:
                m = json.loads(await asyncio.wait_for(ws.recv(), 30))
                if m["type"] == "finished":
                    seen.append(m)
                    break
            return seen

    seen = asyncio.run(main())
    kinds = [(m["type"], m.get("duplicate", False)) for m in seen if m["type"] != "progress"]
    assert kinds == [("started", False), ("started", True), ("finished", False), ("finished", True)]
    assert seen[-1]["status"] == "success"
    assert len([ln for ln in log.read_text().splitlines() if " start " in ln]) == 1


def test_hanging_command_is_killed_at_timeout_with_its_children(arm, tools, tmp_path):
    child = tmp_path / "child.pid"

    async def main():
        client, rec = await client_for(arm, tools.TOKEN)
        await client.submit(req("t7:h", "hang_kill", child=str(child)))
        await rec.wait(lambda: "t7:h" in rec.finished)
        await client.close()
        return rec

    rec = asyncio.run(main())
    status, _, message = rec.finished["t7:h"]
    assert status == "error" and message == "timed out after 0.5 s"
    pid = int(child.read_text())
    tools.wait_until(lambda: not tools.pid_alive(pid), 10, "the child of the hung action to die")


def test_cancel_kills_the_action_and_suspend_resume(arm, tools, tmp_path):
    log = tmp_path / "log"

    def pids(tag):
        return {
            ln.split()[0]: int(ln.split()[2])
            for ln in log.read_text().splitlines()
            if f" {tag} " in ln
        }

    def state(pid):
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]

    async def main():
        client, rec = await client_for(arm, tools.TOKEN)
        await client.submit(req("t8:c", "hang", log=str(log)))
        await client.submit(req("t8:s", "slow", log=str(log)))
        await client.submit(req("t8:p", "plain"))
        await rec.wait(lambda: {"t8:c", "t8:s", "t8:p"} <= set(rec.started))
        await asyncio.to_thread(
            tools.wait_until, lambda: log.exists() and {"t8:c", "t8:s"} <= set(pids("start"))
        )
        assert await client.suspend("t8:p") is False  # not suspendable
        assert await client.suspend("t8:s") is True
        pid = pids("start")["t8:s"]
        await asyncio.to_thread(tools.wait_until, lambda: state(pid) == "T", 10, "SIGSTOP")
        await client.resume("t8:s")
        await asyncio.to_thread(tools.wait_until, lambda: state(pid) != "T", 10, "SIGCONT")
        await client.cancel("t8:c")
        await rec.wait(lambda: {"t8:s", "t8:p"} <= set(rec.finished))
        await client.close()
        return rec, pids("start")["t8:c"]

    rec, hung = asyncio.run(main())
    assert rec.finished["t8:s"][0] == "success" and rec.finished["t8:p"][0] == "success"
    assert "t8:c" not in rec.finished  # a cancelled request is not reported again
    tools.wait_until(lambda: not tools.pid_alive(hung), 10, "the cancelled action to die")


def test_bad_task_description_is_refused_with_exit_2(tools, tmp_path, capsys):
    from backend.cli import main

    cfg = tools.write_config(
        tmp_path / "bad.toml", "arm", [{"name": "x", "argv": ["run", "{nope}"]}]
    )
    assert main(["task-server", "--config", str(cfg), "--port", "0"]) == 2
    err = capsys.readouterr().err
    assert "bad.toml: action[x]: argv uses {nope}, which is not a declared parameter" in err


def test_a_nul_byte_in_a_string_parameter_is_a_bad_parameter(arm, tools, tmp_path):
    """No argv entry can hold a NUL byte: refused before anything is spawned,
    not an exec failure inside the server."""
    log = str(tmp_path / "log")

    async def main():
        client, rec = await client_for(arm, tools.TOKEN)
        await client.submit(req("nul:a", "logged_move", speed=0.5, log=log + "\x00.txt"))
        await client.submit(req("nul:b", "logged_move", speed=10.0**300, log=log))
        await rec.wait(lambda: len(rec.finished) == 2)
        await client.close()
        return rec

    rec = asyncio.run(main())
    status, _, message = rec.finished["nul:a"]
    assert status == "error" and message.startswith("bad_parameter: ")
    assert "parameter log: must not contain a NUL byte" in message
    status, _, message = rec.finished["nul:b"]
    assert status == "error" and "parameter speed: must be a finite number" in message
    assert not Path(log).exists()

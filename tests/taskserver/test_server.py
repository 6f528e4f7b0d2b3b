"""A real task server process on loopback, spoken to by the real client
(and by raw websocket frames for the protocol edge cases)."""

from __future__ import annotations

import asyncio
import json
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest
from websockets.asyncio.client import connect

from backend.taskserver.client import TaskServerClient, TaskServerUnreachable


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

    def action_finished(self, rid, status, duration_s=None, cost=None, message=None):
        self.finished[rid] = (status, cost, message)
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


def test_actions_events_status_cost_and_exit_codes(servers, tools, tmp_path):
    s = servers.start(
        "arm",
        [
            {
                "name": "move",
                "primitive_task": "move",
                "argv": tools.act(
                    "--events", "started_moving,arrived", "--status", "success", "--cost", "{speed}"
                ),
                "status_from": "json_lines",
                "parameters": {"speed": {"type": "float", "min": 0, "max": 1, "default": 0.5}},
            },
            {
                "name": "fails",
                "argv": tools.act("--exit", "1"),
                "exit_codes": {"0": "success", "1": "failure"},
            },
            {"name": "odd_exit", "argv": tools.act("--exit", "7")},
            {"name": "silent", "argv": tools.act(), "status_from": "json_lines"},
            {
                "name": "both",
                "argv": tools.act("--status", "error", "--exit", "0"),
                "status_from": "both",
            },
        ],
    )

    async def main():
        client, rec = await client_for(s, tools.TOKEN)
        await client.submit(req("r1", "move", "move", speed=0.25))
        for rid, action in [("r2", "fails"), ("r3", "odd_exit"), ("r4", "silent"), ("r5", "both")]:
            await client.submit(req(rid, action))
        await rec.wait(lambda: len(rec.finished) == 5)
        await client.close()
        return rec

    rec = asyncio.run(main())
    assert [e for r, e in rec.events if r == "r1"] == ["started_moving", "arrived"]
    assert rec.finished["r1"][:2] == ("success", 0.25)
    assert rec.finished["r2"][0] == "failure"
    assert (
        rec.finished["r3"][0] == "error"
        and "exit code 7 not in exit_codes" in rec.finished["r3"][2]
    )
    assert rec.finished["r4"][0] == "error" and "no status line" in rec.finished["r4"][2]
    assert rec.finished["r5"][0] == "error"  # the JSON status wins over exit code 0
    assert set(rec.started) == {"r1", "r2", "r3", "r4", "r5"}


def test_wrong_token_is_refused(servers, tools):
    s = servers.start("arm", [{"name": "noop", "argv": ["true"]}])

    async def main():
        with pytest.raises(
            TaskServerUnreachable, match="refused the connection: unauthorized: wrong token"
        ):
            await client_for(s, "not-the-token")

    asyncio.run(main())


def test_version_mismatch_and_first_message_must_be_hello(servers, tools):
    s = servers.start("arm", [{"name": "noop", "argv": ["true"]}])

    async def main():
        async with connect(s.url) as ws:
            await ws.send(json.dumps({"type": "hello", "version": 99, "token": tools.TOKEN}))
            reply = json.loads(await ws.recv())
            assert reply["code"] == "version_mismatch" and "version 99" in reply["message"]
        async with connect(s.url) as ws:
            await ws.send(json.dumps({"type": "execute", "id": "x", "action": "noop"}))
            reply = json.loads(await ws.recv())
            assert reply["code"] == "bad_message" and "hello" in reply["message"]

    asyncio.run(main())


def test_undeclared_action_and_bad_parameters_are_refused(servers, tools, tmp_path):
    log = tmp_path / "log"
    s = servers.start(
        "arm",
        [
            {
                "name": "move",
                "primitive_task": "move",
                "argv": tools.act("--log", str(log), "--speed", "{speed}"),
                "parameters": {"speed": {"type": "float", "min": 0, "max": 1}},
            }
        ],
    )

    async def main():
        client, rec = await client_for(s, tools.TOKEN)
        await client.submit(req("a", "rm_rf"))
        await client.submit(req("b", "move", speed=2.0))
        await client.submit(req("c", "move", speed="fast"))
        await client.submit(req("d", "move", speed=0.5, extra=1))
        await client.submit(req("e", "move"))
        await client.submit(req("f", "move", "grasp", speed=0.5))
        await rec.wait(lambda: len(rec.finished) == 6)
        await client.close()
        return rec

    rec = asyncio.run(main())
    msgs = {rid: m for rid, (st, _, m) in rec.finished.items() if st == "error"}
    assert msgs["a"] == "unknown_action: action 'rm_rf' is not declared on task server 'arm'"
    assert msgs["b"] == "bad_parameter: action move parameter speed: 2.0 is above the maximum 1"
    assert "must be a number" in msgs["c"]
    assert "parameter extra: not declared" in msgs["d"]
    assert "parameter speed: required" in msgs["e"]
    assert "translates primitive task 'move', not 'grasp'" in msgs["f"]
    assert not log.exists()  # nothing was executed


def test_several_actions_run_concurrently(servers, tools, tmp_path):
    # a waits for the file b creates and vice versa: only concurrent runs finish.
    fa, fb = str(tmp_path / "a"), str(tmp_path / "b")
    s = servers.start(
        "arm",
        [
            {"name": "a", "argv": tools.act("--touch", fa, "--wait-file", fb), "timeout_s": 20},
            {"name": "b", "argv": tools.act("--touch", fb, "--wait-file", fa), "timeout_s": 20},
        ],
    )

    async def main():
        client, rec = await client_for(s, tools.TOKEN)
        await client.submit(req("ra", "a"))
        await client.submit(req("rb", "b"))
        await rec.wait(lambda: len(rec.finished) == 2)
        await client.close()
        return rec

    rec = asyncio.run(main())
    assert rec.finished["ra"][0] == rec.finished["rb"][0] == "success"


def test_requests_are_idempotent_by_id(servers, tools, tmp_path):
    log = tmp_path / "log"
    s = servers.start(
        "arm", [{"name": "once", "argv": tools.act("--log", str(log), "--sleep", "0.3")}]
    )

    async def main():
        async with connect(s.url) as ws:
            await ws.send(json.dumps({"type": "hello", "version": 1, "token": tools.TOKEN}))
            assert json.loads(await ws.recv())["type"] == "welcome"
            execute = json.dumps({"type": "execute", "id": "same", "action": "once"})
            await ws.send(execute)
            await ws.send(execute)  # while running
            seen = []
            while not any(m["type"] == "finished" for m in seen):
                m = json.loads(await ws.recv())
                if m["type"] != "heartbeat":
                    seen.append(m)
            await ws.send(execute)  # after the end
            while True:
                m = json.loads(await ws.recv())
                if m["type"] == "finished":
                    seen.append(m)
                    break
            return seen

    seen = asyncio.run(main())
    kinds = [(m["type"], m.get("duplicate", False)) for m in seen if m["type"] != "progress"]
    assert kinds == [("started", False), ("started", True), ("finished", False), ("finished", True)]
    assert seen[-1]["status"] == "success"
    assert len([ln for ln in log.read_text().splitlines() if " start " in ln]) == 1


def test_hanging_command_is_killed_at_timeout_with_its_children(servers, tools, tmp_path):
    child = tmp_path / "child.pid"
    s = servers.start(
        "arm",
        [
            {
                "name": "hang",
                "argv": tools.act("--hang", "--ignore-term", "--spawn-child", str(child)),
                "timeout_s": 0.5,
                "kill_grace_s": 0.2,
            }
        ],
    )

    async def main():
        client, rec = await client_for(s, tools.TOKEN)
        await client.submit(req("h", "hang"))
        await rec.wait(lambda: "h" in rec.finished)
        await client.close()
        return rec

    rec = asyncio.run(main())
    status, _, message = rec.finished["h"]
    assert status == "error" and message == "timed out after 0.5 s"
    pid = int(child.read_text())
    tools.wait_until(lambda: not tools.pid_alive(pid), 10, "the child of the hung action to die")


def test_cancel_kills_the_action_and_suspend_resume(servers, tools, tmp_path):
    log = tmp_path / "log"
    s = servers.start(
        "arm",
        [
            {"name": "hang", "argv": tools.act("--log", str(log), "--hang")},
            {
                "name": "slow",
                "argv": tools.act("--log", str(log), "--sleep", "0.5"),
                "suspendable": True,
            },
            {"name": "plain", "argv": tools.act("--sleep", "0.2")},
        ],
    )

    def pids(tag):
        return {
            ln.split()[0]: int(ln.split()[2])
            for ln in log.read_text().splitlines()
            if f" {tag} " in ln
        }

    def state(pid):
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]

    async def main():
        client, rec = await client_for(s, tools.TOKEN)
        await client.submit(req("c", "hang"))
        await client.submit(req("s", "slow"))
        await client.submit(req("p", "plain"))
        await rec.wait(lambda: {"c", "s", "p"} <= set(rec.started))
        await asyncio.to_thread(
            tools.wait_until, lambda: log.exists() and {"c", "s"} <= set(pids("start"))
        )
        assert await client.suspend("p") is False  # not suspendable
        assert await client.suspend("s") is True
        pid = pids("start")["s"]
        await asyncio.to_thread(tools.wait_until, lambda: state(pid) == "T", 10, "SIGSTOP")
        await client.resume("s")
        await asyncio.to_thread(tools.wait_until, lambda: state(pid) != "T", 10, "SIGCONT")
        await client.cancel("c")
        await rec.wait(lambda: {"s", "p"} <= set(rec.finished))
        await client.close()
        return rec, pids("start")["c"]

    rec, hung = asyncio.run(main())
    assert rec.finished["s"][0] == "success" and rec.finished["p"][0] == "success"
    assert "c" not in rec.finished  # a cancelled request is not reported again
    tools.wait_until(lambda: not tools.pid_alive(hung), 10, "the cancelled action to die")


def test_bad_task_description_is_refused_with_exit_2(tools, tmp_path):
    import subprocess

    cfg = tools.write_config(
        tmp_path / "bad.toml", "arm", [{"name": "x", "argv": ["run", "{nope}"]}]
    )
    out = subprocess.run(
        [sys.executable, "-m", "backend.cli", "task-server", "--config", str(cfg), "--port", "0"],
        cwd=tools.REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2
    assert "bad.toml: action[x]: argv uses {nope}, which is not a declared parameter" in out.stderr

"""No action process outlives its control: real task-server processes,
killed (-9) or frozen (SIGSTOP) while an action with children and an
escaped grandchild (its own session) runs; and an action's leftovers die
with the action. Processes are found independently of the code under test,
by the request id the server puts in every action's environment."""

from __future__ import annotations

import asyncio
import os
import uuid

import pytest
from websockets.asyncio.client import connect

from backend.taskserver import protocol as M
from tests.conftest import processes_with_env

# Real processes, found through Linux /proc.
pytestmark = pytest.mark.slow

# A shell with two children in its group and one in its own session.
FAMILY = ["sh", "-c", "sleep 1000 & setsid sleep 1000 & sleep 1000; wait"]


def with_request_id(rid: str) -> list[int]:
    """Live (non-zombie) processes whose environment has RTM_REQUEST_ID=rid."""
    return list(processes_with_env("RTM_REQUEST_ID", rid))


def zombie_children(pid: int) -> list[int]:
    """Children of pid that have ended but were never reaped."""
    found = []
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat", "rb") as fh:
                fields = fh.read().rsplit(b")", 1)[1].split()
        except OSError:
            continue
        if fields[0] == b"Z" and int(fields[1]) == pid:
            found.append(int(name))
    return found


def stopped(pid: int) -> bool:
    with open(f"/proc/{pid}/stat", "rb") as fh:
        return fh.read().rsplit(b")", 1)[1].split()[0] in (b"T", b"t")


async def execute(url: str, token: str, rid: str, action: str):
    ws = await connect(url)
    await ws.send(M.encode(M.Hello(version=M.PROTOCOL_VERSION, token=token)))
    assert isinstance(M.parse_message(await asyncio.wait_for(ws.recv(), 30)), M.Welcome)
    await ws.send(M.encode(M.Execute(id=rid, action=action)))
    return ws


def new_id(prefix: str) -> str:
    """A request id no other run of these tests used (the scan is machine-wide)."""
    return f"{prefix}:{uuid.uuid4().hex}"


async def finished(ws, rid: str) -> M.Finished:
    while True:
        msg = M.parse_message(await asyncio.wait_for(ws.recv(), 30))
        if isinstance(msg, M.Finished) and msg.id == rid:
            return msg


async def family_running(server, tools, prefix: str):
    """The family action started under a fresh request id, once its four
    processes (sh and three sleeps, one of them in its own session) run:
    the request id and the open websocket."""
    rid = new_id(prefix)
    ws = await execute(server.url, tools.TOKEN, rid, "family")
    await asyncio.to_thread(
        tools.wait_until, lambda: len(with_request_id(rid)) == 4, 20, "the family"
    )
    return rid, ws


def test_kill9_of_the_server_leaves_no_action_process(servers, tools):
    server = servers.start("fam", [{"name": "family", "argv": FAMILY}])

    async def main():
        rid, ws = await family_running(server, tools, "k9")
        server.kill()
        await asyncio.to_thread(
            tools.wait_until, lambda: not with_request_id(rid), 20, "no action process left"
        )
        await ws.close()

    asyncio.run(main())
    assert not server.proc.alive()


def test_frozen_server_actions_die_within_the_lease(servers, tools):
    # heartbeat 0.2 s x 5 missed: lease 1 s; kill grace 0.3 s
    server = servers.start(
        "frz", [{"name": "family", "argv": FAMILY, "kill_grace_s": 0.3}], heartbeat_s=0.2
    )

    async def main():
        rid, ws = await family_running(server, tools, "fz")
        server.freeze()
        try:
            # lease (1 s) + grace (0.3 s) plus scheduling slack, while frozen
            await asyncio.to_thread(
                tools.wait_until, lambda: not with_request_id(rid), 15, "the fence"
            )
            assert stopped(server.proc.pid)  # the server did not do it
        finally:
            server.thaw()
        await ws.close()
        # Thawed, the server knows the action ended and did not succeed.
        again = await execute(server.url, tools.TOKEN, rid, "family")
        fin = await finished(again, rid)
        assert fin.duplicate and fin.status in ("error", "cancelled")
        await again.close()

    asyncio.run(main())


def test_what_an_action_leaves_behind_ends_with_it(servers, tools):
    # one leftover in the group, one in its own session without the pipes
    leaves = ["sh", "-c", "sleep 1000 & setsid sleep 1000 >/dev/null 2>&1 & echo started"]
    server = servers.start("lb", [{"name": "leaves", "argv": leaves}])

    async def main():
        rid = new_id("lb")
        ws = await execute(server.url, tools.TOKEN, rid, "leaves")
        fin = await finished(ws, rid)
        assert fin.status == "success"
        await asyncio.to_thread(
            tools.wait_until, lambda: not with_request_id(rid), 10, "the leftover sleeps"
        )
        # the server, their subreaper, reaped them too
        await asyncio.to_thread(
            tools.wait_until, lambda: not zombie_children(server.proc.pid), 10, "no zombies"
        )
        await ws.close()

    asyncio.run(main())

"""Task servers over Zenoh on loopback, with real processes: a Python router
(``rtm zenoh-router``), servers in client mode through it and one in peer
mode, ``rtm run`` of the pick-and-place net over them, a kill -9 seen by
liveliness, a frozen server seen by the heartbeat, a gone executor whose
actions are cancelled, idempotent request ids, and mTLS refusing a peer
without a certificate."""

from __future__ import annotations

import asyncio
import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from backend import launch
from backend.executor.actions import RoutingBackend
from backend.executor.driver import Driver
from backend.executor.interpreter import Interpreter
from backend.executor.locations import load_locations
from backend.executor.records import ListSink
from backend.petri.io import load_net_file
from backend.taskserver.client import TaskServerUnreachable
from backend.taskserver.transports import client_of
from backend.taskserver.zenoh_client import ZenohTaskServerClient
from backend.zenohnet.session import SessionSpec
from tests.conftest import free_port

from .conftest import REPO, at_first_grasp, first_grasp_started, grasp_lines, run_beside

pytestmark = pytest.mark.slow

EXEC = REPO / "nets" / "examples" / "exec"


def start_router(tmp: Path, *extra: str) -> tuple[launch.Launched, str]:
    """``rtm zenoh-router`` on a free port, ready at its "listening on" line."""
    locator = f"tcp/127.0.0.1:{free_port()}"
    proc = launch.Launched(
        launch.rtm("zenoh-router", "--listen", locator, *extra),
        name="rtm zenoh-router",
        log=tmp / "router.log",
    )
    try:
        proc.wait_line(" listening on ", 30)
    except launch.LaunchError:
        proc.stop(timeout_s=5)
        raise
    return proc, locator


@pytest.fixture(scope="module")
def router(tmp_path_factory):
    proc, locator = start_router(tmp_path_factory.mktemp("router"))
    yield locator
    proc.send(signal.SIGKILL)
    proc.stop(timeout_s=10)


def zenoh_args(*, connect: str | None = None, listen: str | None = None) -> tuple[str, ...]:
    if connect is not None:
        return ("--transport", "zenoh", "--connect", connect)
    assert listen is not None
    return ("--transport", "zenoh", "--listen", listen)


@pytest.fixture(scope="module")
def vision(module_servers, tools, router):
    """locate_blob in client mode through the router."""
    actions = [
        {
            "name": "locate_blob",
            "primitive_task": "locate",
            "argv": tools.act("--events", "object_seen", "--status", "success"),
            "status_from": "json_lines",
        }
    ]
    cfg = tools.write_config(module_servers.tmp / "vision.toml", "vision", actions)
    return module_servers.start_config("vision", cfg, args=zenoh_args(connect=router))


@pytest.fixture(scope="module")
def home(module_servers, tools):
    """go_home in peer mode, listening on its own endpoint."""
    actions = [{"name": "go_home", "argv": tools.act("--sleep", "0.1")}]
    cfg = tools.write_config(module_servers.tmp / "home.toml", "home", actions)
    locator = f"tcp/127.0.0.1:{free_port()}"
    module_servers.start_config("home", cfg, args=zenoh_args(listen=locator))
    return locator


def start_arm(servers, tools, tmp_path, router, grasp_args):
    log = tmp_path / "grasp.log"
    actions = [
        {
            "name": "grasp_object",
            "primitive_task": "grasp",
            "argv": tools.act("--log", str(log), *grasp_args),
            "parameters": {"force": {"type": "float", "min": 0, "max": 1}},
            "timeout_s": 60,
        }
    ]
    cfg = tools.write_config(tmp_path / "arm.toml", "arm", actions)
    return servers.start_config("arm", cfg, args=zenoh_args(connect=router)), log


def write_locations(tmp_path: Path, router: str, home: str, tools) -> Path:
    path = tmp_path / "locations.toml"
    lines = []
    for name, locator in (("arm", router), ("vision", router), ("home", home)):
        lines += [
            f"[servers.{name}]",
            'transport = "zenoh"',
            f'connect = "{locator}"',
            f'token = "{tools.TOKEN}"',
            "",
        ]
    lines += [
        "[actions]",
        'grasp_object = "arm"',
        'locate_blob = "vision"',
        'go_home = "home"',
    ]
    path.write_text("\n".join(lines), encoding="utf-8")
    return path


def make_driver(locations: Path, *, max_firings: int = 400):
    doc = load_net_file(EXEC / "pick_place.json")
    locs = load_locations(locations)
    sink = ListSink()
    interp = Interpreter(doc, sink=sink, server_for=locs.server_for, max_firings=max_firings)
    clients = {name: client_of(name, addr) for name, addr in locs.servers.items()}
    for client in clients.values():
        client.reconnect_delay_s = 0.05
    return Driver(interp, RoutingBackend(clients)), sink, clients


def test_rtm_run_reaches_the_goal_over_zenoh(servers, vision, home, router, tools, tmp_path):
    start_arm(servers, tools, tmp_path, router, ["--sleep", "0.1"])
    locations = write_locations(tmp_path, router, home, tools)
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "backend.cli",
            "run",
            str(EXEC / "pick_place.json"),
            "--locations",
            str(locations),
            "--json",
            "--timeout",
            "60",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    records = [json.loads(line) for line in out.stdout.splitlines()]
    assert records[-1]["type"] == "run_finished" and records[-1]["reason"] == "goal"
    finished = [r for r in records if r["type"] == "action_finished"]
    assert [(r["action"], r["status"]) for r in finished] == [
        ("locate_blob", "success"),
        ("grasp_object", "success"),
    ]
    # the event travelled as a publication and fired t_located
    assert any(r["type"] == "event" and r["event"] == "object_seen" for r in records)
    assert {r["server"] for r in records if r["type"] == "dispatched"} == {"vision", "arm"}


def test_kill_9_is_seen_by_liveliness_and_the_net_recovers(
    servers, vision, home, router, tools, tmp_path
):
    arm, log = start_arm(servers, tools, tmp_path, router, ["--hang-first", str(tmp_path / "h")])
    driver, sink, clients = make_driver(write_locations(tmp_path, router, home, tools))

    # SIGKILL mid-action, then the recovery, then a restart
    reason = run_beside(
        driver, lambda: at_first_grasp(log, sink, arm.kill, lambda: servers.restart(arm)), 90
    )
    assert reason == "goal", "\n".join(r.model_dump_json(exclude_none=True) for r in sink.records)
    grasps = [r for r in sink.of_type("action_finished") if r.action == "grasp_object"]
    first = grasps[0]
    assert first.status == "error"
    assert "task server 'arm'" in first.message and "liveliness token deleted" in first.message
    after = sink.records[sink.records.index(first) + 1]
    assert after.type == "fired" and after.transition == "t_grasp_error"  # the recovery branch
    assert grasps[-1].status == "success"
    starts = [rid for rid, kind, _ in grasp_lines(log) if kind == "start"]
    assert len(starts) == len(set(starts))  # nothing executed twice
    assert clients["arm"].connections >= 2  # welcomed again by the restarted server
    # fenced until the warden surely killed it, cleared once the server said it is gone
    fence = next(r for r in sink.of_type("action_fenced"))
    cleared = next(r for r in sink.of_type("fence_cleared"))
    assert fence.request_id == cleared.request_id == first.request_id and fence.server == "arm"
    assert fence.seq < first.seq < cleared.seq and "fenced" in first.message
    hung_pid = next(pid for rid, kind, pid in grasp_lines(log) if rid == first.request_id)
    tools.wait_until(lambda: not tools.pid_alive(hung_pid), 15, "the orphaned action to die")


def test_frozen_server_is_seen_by_the_heartbeat(servers, vision, home, router, tools, tmp_path):
    arm, log = start_arm(servers, tools, tmp_path, router, ["--hang-first", str(tmp_path / "h")])
    driver, sink, clients = make_driver(write_locations(tmp_path, router, home, tools))

    # the process stops; only the missing heartbeat tells
    assert run_beside(driver, lambda: at_first_grasp(log, sink, arm.freeze, arm.thaw), 90) == "goal"
    grasps = [r for r in sink.of_type("action_finished") if r.action == "grasp_object"]
    dead_after = clients["arm"].welcome.dead_after_s
    assert grasps[0].status == "error"
    # heartbeat 0.2 s x 5 missed beats: well inside the 3 s session lease
    assert f"no heartbeat for {dead_after:g} s" in grasps[0].message, grasps[0].message
    lines = grasp_lines(log)
    stale = next(pid for rid, kind, pid in lines if rid == grasps[0].request_id)
    tools.wait_until(lambda: not tools.pid_alive(stale), 15, "the stale action to be cancelled")


class Recorder:
    def __init__(self) -> None:
        self.log: list[tuple] = []

    def action_started(self, request_id: str) -> None:
        self.log.append(("started", request_id))

    def action_event(self, request_id: str, event: str) -> None:
        self.log.append(("event", request_id, event))

    def action_finished(self, request_id, outcome):
        self.log.append(("finished", request_id, outcome.status, outcome.message))


class Req:
    def __init__(self, rid: str, action: str, task: str = "", **parameters) -> None:
        self.request_id, self.action, self.task = rid, action, task
        self.server = None
        self.parameters = parameters


def test_gone_executor_cancels_its_actions_and_ids_are_idempotent(servers, router, tools, tmp_path):
    _, log = start_arm(servers, tools, tmp_path, router, ["--hang"])
    rec = Recorder()

    async def main():
        one = ZenohTaskServerClient("arm", SessionSpec(connect=(router,)), tools.TOKEN)
        await one.start(rec)
        await one.submit(Req("r:1", "grasp_object", "grasp", force=0.5))
        await one.submit(Req("r:1", "grasp_object", "grasp", force=0.5))  # same id again
        await one.submit(Req("r:2", "nope"))
        await asyncio.to_thread(tools.wait_until, lambda: first_grasp_started(log))
        await one.close()  # its liveliness token goes: the server cancels r:1

    asyncio.run(main())
    # the repeated execute is answered 'started' (duplicate) and never runs
    # again; the undeclared action is refused naming it
    assert rec.log[:2] == [("started", "r:1"), ("started", "r:1")]
    assert rec.log[2][:3] == ("finished", "r:2", "error") and "unknown_action" in rec.log[2][3]
    assert "'nope' is not declared on task server 'arm'" in rec.log[2][3]
    pid = grasp_lines(log)[0][2]
    tools.wait_until(lambda: not tools.pid_alive(pid), 15, "the gone executor's action to die")
    assert [kind for _, kind, _ in grasp_lines(log)].count("start") == 1


def test_wrong_token_is_refused(router, vision, tools):
    async def main():
        client = ZenohTaskServerClient("vision", SessionSpec(connect=(router,)), "wrong-token-xx")
        with pytest.raises(TaskServerUnreachable, match="unauthorized: wrong token"):
            await client.start(Recorder())

    asyncio.run(main())


def openssl(*args: str, cwd: Path) -> None:
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True)


@pytest.fixture(scope="module")
def certs(tmp_path_factory) -> Path:
    """A CA and two certificates it signed (server, client), for 127.0.0.1."""
    d = tmp_path_factory.mktemp("certs")
    openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2", "-subj", "/CN=rtm-test-ca",
            "-keyout", "ca.key", "-out", "ca.pem", cwd=d)  # fmt: skip
    (d / "san.cnf").write_text("subjectAltName=IP:127.0.0.1,DNS:localhost\n")
    for who in ("server", "client"):
        openssl("req", "-newkey", "rsa:2048", "-nodes", "-subj", f"/CN=rtm-{who}",
                "-keyout", f"{who}.key", "-out", f"{who}.csr", cwd=d)  # fmt: skip
        openssl("x509", "-req", "-in", f"{who}.csr", "-CA", "ca.pem", "-CAkey", "ca.key",
                "-CAcreateserial", "-days", "2", "-extfile", "san.cnf", "-out", f"{who}.pem", cwd=d)  # fmt: skip
    return d


def tls_config(path: Path, certs: Path, *, listen: bool, with_cert: bool = True) -> Path:
    tls: dict[str, object] = {"root_ca_certificate": str(certs / "ca.pem")}
    if listen:
        tls |= {
            "listen_private_key": str(certs / "server.key"),
            "listen_certificate": str(certs / "server.pem"),
            "enable_mtls": True,
        }
    elif with_cert:
        tls |= {
            "connect_private_key": str(certs / "client.key"),
            "connect_certificate": str(certs / "client.pem"),
            "enable_mtls": True,
        }
    path.write_text(json.dumps({"transport": {"link": {"tls": tls}}}), encoding="utf-8")
    return path


def test_mtls_refuses_a_peer_without_a_certificate(servers, tools, tmp_path, certs):
    locator = f"tls/127.0.0.1:{free_port()}"
    actions = [{"name": "go_home", "argv": tools.act()}]
    cfg = tools.write_config(tmp_path / "secure.toml", "secure", actions)
    server_tls = tls_config(tmp_path / "server.json5", certs, listen=True)
    servers.start_config(
        "secure", cfg, args=(*zenoh_args(listen=locator), "--zenoh-config", str(server_tls))
    )

    async def attempt(config: Path) -> ZenohTaskServerClient:
        spec = SessionSpec(connect=(locator,), config_file=str(config), connect_timeout_s=2.0)
        client = ZenohTaskServerClient("secure", spec, tools.TOKEN, connect_timeout_s=2.0)
        await client.start(Recorder())
        return client

    async def main():
        good = await attempt(tls_config(tmp_path / "client.json5", certs, listen=False))
        assert good.welcome is not None and good.welcome.server == "secure"
        await good.close()
        bare = tls_config(tmp_path / "bare.json5", certs, listen=False, with_cert=False)
        with pytest.raises(TaskServerUnreachable, match="cannot connect"):
            await attempt(bare)

    asyncio.run(main())


def test_service_health_probe_reaches_zenoh_servers(vision, router, tools, tmp_path):
    from backend.executor.locations import LocationMap, ServerAddress
    from backend.services.runs_health import HealthMonitor

    locations = LocationMap(
        {
            "vision": ServerAddress(
                "vision", f"zenoh {router}", tools.TOKEN, "zenoh", router, None
            ),
            "nobody": ServerAddress(
                "nobody", f"zenoh {router}", tools.TOKEN, "zenoh", router, None
            ),
        }
    )

    async def main():
        monitor = HealthMonitor(lambda: locations, retry_s=0.2)
        monitor.start()
        try:
            for _ in range(600):
                h, n = monitor.health.get("vision"), monitor.health.get("nobody")
                if h is not None and h.connected and n is not None and n.problem:
                    break
                await asyncio.sleep(0.05)
            return {p.name: p.model_dump(mode="json") for p in monitor.public()}
        finally:
            await monitor.stop()

    health = asyncio.run(main())
    assert health["vision"]["connected"] and health["vision"]["actions"] == ["locate_blob"]
    assert (
        health["vision"]["url"] == f"zenoh {router}" and health["vision"]["protocol_version"] == 1
    )
    assert not health["nobody"]["connected"] and "no answer" in (health["nobody"]["problem"] or "")


def test_zenoh_config_is_relative_to_the_location_file(tmp_path):
    (tmp_path / "sub").mkdir()
    path = tmp_path / "sub" / "loc.toml"
    path.write_text(
        '[servers.a]\ntransport = "zenoh"\nconnect = "tls/127.0.0.1:7447"\n'
        'token = "t0123456789"\nzenoh_config = "client.json5"\n'
    )
    assert load_locations(path).servers["a"].zenoh_config == str(tmp_path / "sub" / "client.json5")


ARM_ONLY = {
    "access_control": {
        "enabled": True,
        "default_permission": "deny",
        "rules": [
            {
                "id": "arm-only",
                "permission": "allow",
                "flows": ["ingress", "egress"],
                "messages": [
                    "put",
                    "delete",
                    "declare_subscriber",
                    "query",
                    "declare_queryable",
                    "reply",
                    "liveliness_token",
                    "declare_liveliness_subscriber",
                    "liveliness_query",
                ],
                "key_exprs": ["rtm/task-server/arm/**"],
            }
        ],
        "subjects": [{"id": "loopback", "interfaces": ["lo"]}],
        "policies": [{"rules": ["arm-only"], "subjects": ["loopback"]}],
    }
}


def test_router_access_control_lets_through_only_the_allowed_server(servers, tools, tmp_path):
    acl = tmp_path / "acl.json5"
    acl.write_text(json.dumps(ARM_ONLY), encoding="utf-8")
    proc, locator = start_router(tmp_path, "--zenoh-config", str(acl))
    try:
        for name in ("arm", "vision"):
            cfg = tools.write_config(
                tmp_path / f"{name}.toml", name, [{"name": "x", "argv": tools.act()}]
            )
            servers.start_config(name, cfg, args=zenoh_args(connect=locator))

        async def main():
            arm = ZenohTaskServerClient("arm", SessionSpec(connect=(locator,)), tools.TOKEN)
            await arm.start(Recorder())
            assert arm.welcome is not None and arm.welcome.server == "arm"
            await arm.close()
            vision = ZenohTaskServerClient(
                "vision", SessionSpec(connect=(locator,)), tools.TOKEN, connect_timeout_s=1.0
            )
            with pytest.raises(TaskServerUnreachable, match="no answer"):
                await vision.start(Recorder())

        asyncio.run(main())
    finally:
        proc.send(signal.SIGKILL)
        proc.stop(timeout_s=10)


def test_every_query_is_admitted_by_its_hello(vision, router, tools):
    """A query's attachment is its hello: version and token checked each time."""
    from backend.taskserver import protocol as M
    from backend.zenohnet.session import open_session, query

    async def main():
        session = await asyncio.to_thread(open_session, SessionSpec(connect=(router,)))
        key = "rtm/task-server/vision/execute"
        execute = M.encode(M.Execute(id="q:1", action="locate_blob")).encode()

        async def ask(attachment: bytes | None) -> M.Error:
            raw, _ = await query(session, key, execute, attachment=attachment)
            reply = M.parse_message(raw)
            assert isinstance(reply, M.Error)
            return reply

        try:
            old = json.dumps({"type": "hello", "version": 2, "token": tools.TOKEN, "client": "c"})
            wrong = json.dumps({"type": "hello", "version": 1, "token": "nope-nope", "client": "c"})
            bad_id = json.dumps(
                {"type": "hello", "version": 1, "token": tools.TOKEN, "client": "a/b"}
            )
            return [
                await ask(old.encode()),
                await ask(wrong.encode()),
                await ask(None),
                await ask(bad_id.encode()),
            ]
        finally:
            await asyncio.to_thread(session.close)

    old, wrong, none, bad_id = asyncio.run(main())
    assert old.code == "version_mismatch" and "version 2" in old.message
    assert wrong.code == "unauthorized"
    assert none.code == "bad_message" and "attachment (hello)" in none.message
    assert bad_id.code == "bad_message" and "hello.client 'a/b'" in bad_id.message


def test_a_run_mixes_websocket_and_zenoh_servers(servers, vision, home, router, tools, tmp_path):
    log = tmp_path / "grasp.log"
    actions = [
        {
            "name": "grasp_object",
            "primitive_task": "grasp",
            "argv": tools.act("--log", str(log)),
            "parameters": {"force": {"type": "float", "min": 0, "max": 1}},
        }
    ]
    arm = servers.start("arm", actions)  # websocket v1
    locations = write_locations(tmp_path, router, home, tools)
    text = locations.read_text().replace(
        f'[servers.arm]\ntransport = "zenoh"\nconnect = "{router}"',
        f'[servers.arm]\nurl = "{arm.url}"',
    )
    locations.write_text(text)
    driver, sink, clients = make_driver(locations)
    assert type(clients["arm"]).__name__ == "TaskServerClient"
    assert isinstance(clients["vision"], ZenohTaskServerClient)
    assert asyncio.run(driver.run(timeout_s=60)) == "goal"
    assert [r.status for r in sink.of_type("action_finished")] == ["success", "success"]


@pytest.mark.parametrize(
    ("flags", "problem"),
    [
        (["--transport", "zenoh"], "needs --connect LOCATOR (client) or --listen LOCATOR (peer)"),
        (["--connect", "tcp/127.0.0.1:7447"], "need --transport zenoh"),
        (
            [
                "--transport",
                "zenoh",
                "--connect",
                "tcp/127.0.0.1:1",
                "--zenoh-config",
                "nope.json5",
            ],
            "zenoh config nope.json5: no such file",
        ),
    ],
)
def test_task_server_zenoh_flags_are_checked(flags, problem, tools, tmp_path):
    cfg = tools.write_config(tmp_path / "t.toml", "t", [{"name": "x", "argv": tools.act()}])
    out = subprocess.run(
        [sys.executable, "-m", "backend.cli", "task-server", "--config", str(cfg), *flags],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2 and problem in out.stderr and "Traceback" not in out.stderr


def test_stop_cancels_the_running_action_over_zenoh(servers, vision, home, router, tools, tmp_path):
    _, log = start_arm(servers, tools, tmp_path, router, ["--hang"])
    driver, sink, _ = make_driver(write_locations(tmp_path, router, home, tools))

    async def operator():
        await asyncio.to_thread(tools.wait_until, lambda: first_grasp_started(log))
        driver.stop(who="op", why="emergency")

    assert run_beside(driver, operator, 60) == "stopped"
    assert len(sink.of_type("stopped")[0].cancelled) == 1
    pid = grasp_lines(log)[0][2]
    tools.wait_until(lambda: not tools.pid_alive(pid), 15, "the cancelled grasp to die")

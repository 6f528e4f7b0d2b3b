"""``rtm run`` and ``rtm task-server`` as processes: exit codes, messages,
JSON-lines records, and replay of a recorded run."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import pytest

from backend.executor.records import records_from_json_lines
from backend.executor.replay import replay_markings
from backend.petri.io import load_net_file
from backend.petri.marking import Marking
from tests.commands.conftest import ACT, CLI_TOKEN
from tests.conftest import EXAMPLES, ROOT, cli_main, free_port, net_doc, rtm_cli, start_task_server

EXEC = EXAMPLES / "exec"
TOKEN = CLI_TOKEN


def test_run_reaches_goal_through_recovery_and_replays(pick_place_servers):
    pick_place_servers.grasp_state.unlink(missing_ok=True)  # first grasp: error
    out = rtm_cli(
        "run",
        str(EXEC / "pick_place.json"),
        "--locations",
        str(pick_place_servers.loc),
        "--json",
        "--markings",
        "--seed",
        "3",
    )
    assert out.returncode == 0, out.stderr
    records = records_from_json_lines(out.stdout)
    assert records[0].type == "run_started" and records[0].seed == 3
    assert records[-1].type == "run_finished" and records[-1].reason == "goal"
    fired = [r.transition for r in records if r.type == "fired"]
    assert fired == [
        "t_start",
        "t_located",
        "t_grasp_error",
        "t_homed",
        "t_start",
        "t_located",
        "t_grasped",
    ]
    grasp = [r for r in records if r.type == "action_finished" and r.action == "grasp_object"]
    assert [(g.status, g.cost) for g in grasp] == [("error", 0.5), ("success", 0.5)]
    doc = load_net_file(EXEC / "pick_place.json")
    replayed = dict(replay_markings(doc, records))
    for r in records:
        if r.type == "fired":
            assert replayed[r.seq] == Marking(r.marking_after)
    assert replayed[records[-1].seq] == Marking(records[-1].marking) == Marking({"done": 1})


@pytest.mark.slow
def test_human_output_without_json(pick_place_servers):
    out = rtm_cli("run", str(EXEC / "pick_place.json"), "--locations", str(pick_place_servers.loc))
    assert out.returncode == 0, out.stderr
    assert "run_finished" in out.stdout and "reason=goal" in out.stdout
    with pytest.raises(json.JSONDecodeError):
        json.loads(out.stdout.splitlines()[0])


def test_unreachable_server_exits_4_naming_it(tmp_path):
    port = free_port()
    loc = tmp_path / "LOC.toml"
    loc.write_text(
        f'[servers.vision]\nurl = "ws://127.0.0.1:{port}"\ntoken = "x"\n'
        f'[servers.arm]\nurl = "ws://127.0.0.1:{port}"\ntoken = "x"\n'
        '[actions]\ngrasp_object = "arm"\ngo_home = "arm"\nlocate_blob = "vision"\n'
    )
    out = rtm_cli(
        "run", str(EXEC / "pick_place.json"), "--locations", str(loc), "--connect-timeout", "2"
    )
    assert out.returncode == 4
    assert f"task server 'arm' at ws://127.0.0.1:{port}: cannot connect" in out.stderr
    assert "Traceback" not in out.stderr


def test_wrong_token_exits_4(pick_place_servers, tmp_path):
    text = pick_place_servers.loc.read_text()
    loc = tmp_path / "LOC.toml"
    loc.write_text(text.replace(f'token = "{TOKEN}"', 'token = "wrong-token"', 1))
    out = rtm_cli("run", str(EXEC / "pick_place.json"), "--locations", str(loc))
    assert out.returncode == 4 and "unauthorized: wrong token" in out.stderr
    assert "task server 'arm' at ws://127.0.0.1:" in out.stderr


def test_bad_inputs_exit_2(tmp_path, capsys):
    loc = tmp_path / "LOC.toml"
    loc.write_text(
        '[servers.arm]\nurl = "ws://127.0.0.1:1"\ntoken = "x"\n[actions]\ngrasp_object = "arm"\n'
    )
    out = rtm_cli("run", str(EXEC / "pick_place.json"), "--locations", str(loc))  # one real process
    assert out.returncode == 2
    assert (
        "primitive task locate action locate_blob: no task server for it in the location file"
        in out.stderr
    )
    code, _, err = cli_main(capsys, "run", str(tmp_path / "missing.json"), "--locations", str(loc))
    assert code == 2 and "no such file" in err
    bad_loc = tmp_path / "bad.toml"
    bad_loc.write_text("[servers.arm]\nurl = 3\n")
    code, _, err = cli_main(
        capsys, "run", str(EXEC / "pick_place.json"), "--locations", str(bad_loc)
    )
    assert code == 2 and "servers.arm.url: must be a ws://" in err
    race = tmp_path / "race.json"
    race.write_text(
        json.dumps(net_doc("p>ta p>tb ta>a tb>b", name=None, marking={"p": 1}, transitions="ta tb"))
    )
    empty_loc = tmp_path / "empty.toml"
    empty_loc.write_text("")
    code, _, err = cli_main(capsys, "run", str(race), "--locations", str(empty_loc))
    assert code == 2 and "transitions ta, tb: conflict on place p" in err
    code, out, err = cli_main(
        capsys, "run", str(race), "--locations", str(empty_loc), "--accept-priority", "--json"
    )
    assert code == 0
    assert [r.transition for r in records_from_json_lines(out) if r.type == "fired"] == ["ta"]
    assert "Traceback" not in err


def test_max_firings_exits_3(tmp_path, capsys):
    loop = tmp_path / "loop.json"
    loop.write_text(
        json.dumps(
            {
                "net": {
                    "places": [{"id": "p", "initial_tokens": 1}],
                    "transitions": [{"id": "t"}],
                    "arcs": [{"source": "p", "target": "t"}, {"source": "t", "target": "p"}],
                }
            }
        )
    )
    empty_loc = tmp_path / "empty.toml"
    empty_loc.write_text("")
    code, out, err = cli_main(
        capsys, "run", str(loop), "--locations", str(empty_loc), "--max-firings", "10", "--json"
    )
    assert code == 3 and "limit" in err
    assert records_from_json_lines(out)[-1].firings == 10


def test_task_server_generates_and_prints_a_token_once(tmp_path):
    cfg = tmp_path / "t.toml"
    cfg.write_text('[server]\nname = "x"\n[[action]]\nname = "noop"\nargv = ["true"]\n')
    proc = subprocess.Popen(
        [sys.executable, "-m", "backend.cli", "task-server", "--config", str(cfg), "--port", "0"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        first = proc.stdout.readline()
        second = proc.stdout.readline()
    finally:
        proc.kill()
        proc.wait(10)
        proc.stdout.close()
    assert first.startswith("token: ") and len(first.split()[1]) >= 24
    assert " listening on ws://127.0.0.1:" in second


@pytest.mark.parametrize(
    ("flag", "value"),
    [("--timeout", "-5"), ("--timeout", "nan"), ("--timeout", "0"), ("--connect-timeout", "-1"),
     ("--connect-timeout", "inf")],
)  # fmt: skip
def test_bad_timeouts_exit_2_before_connecting(tmp_path, capsys, flag, value):
    # used to be accepted: a negative or NaN --timeout, a negative --connect-timeout
    # (then "cannot connect (timed out during opening handshake)", exit 4)
    loc = tmp_path / "LOC.toml"
    loc.write_text(
        '[servers.arm]\nurl = "ws://127.0.0.1:1"\ntoken = "x"\n'
        '[servers.vision]\nurl = "ws://127.0.0.1:1"\ntoken = "x"\n'
        '[actions]\ngrasp_object = "arm"\ngo_home = "arm"\nlocate_blob = "vision"\n'
    )
    code, _, err = cli_main(
        capsys, "run", str(EXEC / "pick_place.json"), "--locations", str(loc), flag, value
    )
    assert code == 2, err
    assert flag in err and "Traceback" not in err


def test_clear_fences_after_lifts_the_fence_of_a_dead_server(tmp_path):
    log = tmp_path / "grasp.log"
    arm = start_task_server(
        tmp_path,
        "arm",
        f"""
[[action]]
name = "grasp_object"
primitive_task = "grasp"
argv = ["{{python}}", "{ACT}", "--log", "{log}", "--hang"]
kill_grace_s = 0.2
[action.parameters]
force = {{ type = "float", min = 0, max = 1 }}
""",
        token=TOKEN,
    )
    vis = start_task_server(
        tmp_path,
        "vision",
        f"""
[[action]]
name = "locate_blob"
argv = ["{{python}}", "{ACT}", "--events", "object_seen", "--status", "success"]
status_from = "json_lines"

[[action]]
name = "go_home"
argv = ["{{python}}", "{ACT}"]
""",
        token=TOKEN,
    )
    loc = tmp_path / "LOC.toml"
    loc.write_text(
        f'[servers.arm]\nurl = "{arm.url}"\ntoken = "{TOKEN}"\n'
        f'[servers.vision]\nurl = "{vis.url}"\ntoken = "{TOKEN}"\n'
        '[actions]\ngrasp_object = "arm"\ngo_home = "vision"\nlocate_blob = "vision"\n',
        encoding="utf-8",
    )
    run = subprocess.Popen(
        [
            *(sys.executable, "-m", "backend.cli", "run", str(EXEC / "pick_place.json")),
            *("--locations", str(loc), "--json", "--max-firings", "9"),
            *("--clear-fences-after", "0.5", "--connect-timeout", "1", "--timeout", "60"),
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 60
        while not (log.exists() and " start " in log.read_text()):
            assert time.monotonic() < deadline and run.poll() is None, "no grasp started"
            time.sleep(0.02)
        arm.send(signal.SIGKILL)  # never comes back: only the operator can clear
        out, err = run.communicate(timeout=90)
    finally:
        if run.poll() is None:
            run.kill()
        run.wait(10)
        arm.stop()
        vis.stop()
    assert run.returncode == 3, err  # --max-firings: the run went on after the fence
    records = records_from_json_lines(out)
    fence = next(r for r in records if r.type == "action_fenced")
    cleared = next(r for r in records if r.type == "fence_cleared")
    assert fence.server == "arm" and cleared.request_id == fence.request_id
    assert cleared.who == "operator" and "--clear-fences-after" in cleared.why
    fired = [r.transition for r in records if r.type == "fired"]
    assert fired[:3] == ["t_start", "t_located", "t_grasp_error"]

"""``rtm run --xes/--csv``, ``rtm export-runs`` and ``rtm conformance`` on the
pick-and-place net against real task servers (the fixture of
tests/commands/test_run_cli.py: the first grasp errors, so the run takes the
recovery branch), and their bad input (exit 2, the flag named)."""

from __future__ import annotations

import csv
import json
from collections import Counter
from pathlib import Path

import pytest

from tests.conftest import cli_main, rtm_cli
from tests.export.helpers import expected_events, read_xes_pm4py

ROOT = Path(__file__).resolve().parents[2]
EXEC = ROOT / "nets" / "examples" / "exec"
NET = EXEC / "pick_place.json"


def test_run_writes_logs_that_pm4py_reads_and_that_replay_with_fitness_one(
    pick_place_servers, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pick_place_servers.grasp_state.unlink(missing_ok=True)  # first grasp: error
    xes, table, jsonl = tmp_path / "run.xes", tmp_path / "run.csv", tmp_path / "run.jsonl"
    out = rtm_cli(
        *("run", str(NET), "--locations", str(pick_place_servers.loc), "--json"),
        *("--seed", "4", "--policy", "first", "--xes", str(xes), "--csv", str(table)),
    )
    assert out.returncode == 0, out.stderr
    jsonl.write_text(out.stdout, encoding="utf-8")
    records = [json.loads(line) for line in out.stdout.splitlines()]
    assert "t_grasp_error" in [r.get("transition") for r in records]
    # dispatches say how their action was chosen, as in service runs
    dispatched = [r for r in records if r["type"] == "dispatched"]
    assert {(d["selection"]["policy"], d["selection"]["draw"]) for d in dispatched} == {
        ("first", "fixed")
    }
    [trace] = list(read_xes_pm4py(xes))
    assert trace.attributes["rtm:seed"] == 4 and trace.attributes["rtm:policy"] == "first"
    assert trace.attributes["concept:name"] == records[0]["run_id"]
    assert Counter(
        (e["concept:name"], e["lifecycle:transition"]) for e in trace
    ) == expected_events(records)
    servers = {r["request_id"]: r["server"] for r in records if r["type"] == "dispatched"}
    for e in trace:
        if e["rtm:kind"] == "action":
            assert e["org:resource"] == servers[e["rtm:request_id"]]
            assert e["rtm:selection"] == "fixed"
    with table.open(encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert [(r["activity"], r["lifecycle"]) for r in rows] == [
        (e["concept:name"], e["lifecycle:transition"]) for e in trace
    ]
    # the same log again from the printed records
    again = tmp_path / "again.xes"
    assert cli_main(capsys, "export-runs", str(jsonl), "-o", str(again))[0] == 0
    assert again.read_text(encoding="utf-8") == xes.read_text(encoding="utf-8")
    # rtm's own run, recovery branch included, fits its net
    code, printed, err = cli_main(capsys, "conformance", str(NET), str(xes), "--json")
    assert code == 0, err
    result = json.loads(printed)
    assert result["fitness"] == 1.0 and result["per_trace"][0]["steps"] == sum(
        r["type"] == "fired" for r in records
    )


def test_bad_input_exits_2_naming_the_flag(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    loc = tmp_path / "LOC.toml"
    loc.write_text('[servers.arm]\nurl = "ws://127.0.0.1:1"\ntoken = "x"\n', encoding="utf-8")
    run = ("run", str(NET), "--locations", str(loc))
    code, _, err = cli_main(capsys, *run, "--policy", "first", "--state", "s.json")
    assert code == 2 and "--state is only used with --policy learned" in err
    code, _, err = cli_main(capsys, *run, "--robot-trace", "t.jsonl")
    assert code == 2 and "--robot-trace is only used with --mcap" in err
    code, _, err = cli_main(capsys, *run, "--exploration", "nan")
    assert code == 2 and "--exploration" in err
    code, _, err = cli_main(capsys, *run, "--xes", str(tmp_path / "no" / "x.xes"))
    assert code == 2 and "--xes" in err and "no such directory" in err
    other = tmp_path / "other.json"
    other.write_text(
        json.dumps({"format": "rtm-learning-state", "version": 1, "tasks": {"p2": {
            "task": "p2", "rho": 0.25, "exploration": 1.0, "steps": 0,
            "actions": [{"name": "a", "cost": 1.0, "estimate": 1.0, "trials": 0,
                         "errors": 0, "probability": 1.0}]}}}),
        encoding="utf-8",
    )  # fmt: skip
    code, _, err = cli_main(capsys, *run, "--state", str(other))
    assert code == 2 and "learning state of p2: not a primitive task of this net" in err
    code, _, err = cli_main(capsys, "export-runs")
    assert code == 2 and "nothing to export" in err
    code, _, err = cli_main(capsys, "export-runs", "--data", str(tmp_path), "--net-id", "x")
    assert code == 2 and "no rtm store" in err
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"seq": 1, "t": 0, "type": "run_started", "marking": {}}\nnot json\n')
    code, _, err = cli_main(capsys, "export-runs", str(bad), "-o", str(tmp_path / "o.xes"))
    assert code == 2 and "line 2: invalid JSON" in err
    assert not (tmp_path / "o.xes").exists() and not (tmp_path / "o.xes.tmp").exists()

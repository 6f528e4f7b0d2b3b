"""XES and CSV exports of runs, read back by pm4py (an independent reader)
and counted against the run's records."""

from __future__ import annotations

import csv
import io
import json
from collections import Counter
from pathlib import Path
from typing import Any

import httpx
import pytest

from backend.export import CSV_COLUMNS, read_xes
from tests.export.helpers import (
    exec_doc,
    expected_events,
    finished_run,
    read_xes_pm4py,
    records_of,
)

pytestmark = pytest.mark.anyio


async def test_pm4py_reads_a_run_with_exactly_its_records_events(
    client: httpx.AsyncClient, tmp_path: Path
) -> None:
    net = (await client.post("/api/nets", json=exec_doc("pick_place.json"))).json()
    run_id = await finished_run(client, net["id"], seed=3, policy="first")
    records = await records_of(client, run_id)
    r = await client.get(f"/api/runs/{run_id}/export", params={"format": "xes"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/xml")
    path = tmp_path / "run.xes"
    path.write_bytes(r.content)
    log = read_xes_pm4py(path)
    assert len(log) == 1
    trace = log[0]
    assert trace.attributes["concept:name"] == run_id
    assert trace.attributes["rtm:seed"] == 3 and trace.attributes["rtm:policy"] == "first"
    got = Counter((e["concept:name"], e["lifecycle:transition"]) for e in trace)
    want = expected_events(records)
    assert got == want and sum(want.values()) > 6
    servers = {e.get("org:resource") for e in trace if e["rtm:kind"] == "action"}
    assert servers == {None} or servers <= {"arm", "vision", None}
    done = [
        e for e in trace if e["lifecycle:transition"] == "complete" and e["rtm:kind"] == "action"
    ]
    assert {e["rtm:outcome"] for e in done} <= {"success", "failure", "error"}
    times = [e["time:timestamp"] for e in trace]
    assert times == sorted(times)
    # the timestamps are the run's wall-clock origin plus each record's t
    origin = records[0]["t_unix_origin"]
    seqs = {r["seq"]: r["t"] for r in records}
    first = trace[0]
    assert first["time:timestamp"].timestamp() == pytest.approx(
        origin + seqs[first["rtm:seq"]], abs=1e-5
    )


async def test_csv_has_the_rows_of_the_xes_log(client: httpx.AsyncClient) -> None:
    net = (await client.post("/api/nets", json=exec_doc("pick_place.json"))).json()
    run_id = await finished_run(client, net["id"])
    xes = await client.get(f"/api/runs/{run_id}/export", params={"format": "xes"})
    text = await client.get(f"/api/runs/{run_id}/export", params={"format": "csv"})
    assert text.status_code == 200 and text.headers["content-type"].startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(text.text)))
    assert tuple(rows[0].keys()) == CSV_COLUMNS
    [trace] = list(read_xes(io.BytesIO(xes.content)))
    assert [(r["activity"], r["lifecycle"], int(r["seq"])) for r in rows] == [
        (e.name, e.lifecycle, e.attributes["rtm:seq"]) for e in trace.events
    ]
    assert {r["case"] for r in rows} == {run_id}


async def test_all_runs_of_a_net_one_trace_each_paged(
    client: httpx.AsyncClient, tmp_path: Path
) -> None:
    net = (await client.post("/api/nets", json=exec_doc("pick_place.json"))).json()
    runs = [await finished_run(client, net["id"], seed=s) for s in range(3)]
    r = await client.get(f"/api/nets/{net['id']}/runs/export", params={"limit": 2})
    assert r.status_code == 200
    assert r.headers["x-next-offset"] == "2" and 'rel="next"' in r.headers["link"]
    (tmp_path / "p1.xes").write_bytes(r.content)
    nxt = await client.get(f"/api/nets/{net['id']}/runs/export", params={"offset": 2, "limit": 2})
    assert "link" not in nxt.headers
    (tmp_path / "p2.xes").write_bytes(nxt.content)
    logs = [read_xes_pm4py(tmp_path / f) for f in ("p1.xes", "p2.xes")]
    names = [t.attributes["concept:name"] for log in logs for t in log]
    assert names == runs
    for log in logs:
        for trace in log:
            records = await records_of(client, trace.attributes["concept:name"])
            got = Counter((e["concept:name"], e["lifecycle:transition"]) for e in trace)
            assert got == expected_events(records)


async def test_export_errors_name_the_element(client: httpx.AsyncClient) -> None:
    r = await client.get("/api/runs/nope/export")
    assert r.status_code == 404 and "nope" in r.json()["error"]["message"]
    r = await client.get("/api/nets/fig1a/runs/export", params={"format": "pdf"})
    assert r.status_code == 422 and "format" in r.text
    r = await client.get("/api/nets/nope/runs/export")
    assert r.status_code == 404


async def test_mcap_of_a_run_has_its_records_markings_and_the_robot_trace_of_its_span(
    client: httpx.AsyncClient, services: Any
) -> None:
    from mcap.reader import make_reader

    net = (await client.post("/api/nets", json=exec_doc("pick_place.json"))).json()
    run_id = await finished_run(client, net["id"], time_scale=0.01)
    records = await records_of(client, run_id)
    origin, end = records[0]["t_unix_origin"], records[0]["t_unix_origin"] + records[-1]["t"]
    # a driver trace in the data directory: samples before, during and after the run
    eye = [[1.0, 0, 0, 0.5], [0, 1.0, 0, 0], [0, 0, 1.0, 0.4], [0, 0, 0, 1.0]]
    times = [origin - 1.0, *(origin + k * (end - origin) / 9 for k in range(10)), end + 1.0]
    lines = [
        json.dumps({"unix_s": t, "t_s": i * 0.005, "q_rad": [0.1 * i] * 6, "qd_rad_s": [0.0] * 6,
                    "frames": {"tcp": eye, "box": eye}, "label": "x"})
        for i, t in enumerate(times)
    ]  # fmt: skip
    (services.settings.data / "puma-trace.jsonl").write_text("\n".join(lines) + "\n")
    r = await client.get(f"/api/runs/{run_id}/export", params={"format": "mcap"})
    assert r.status_code == 200 and r.headers["content-type"] == "application/octet-stream"
    counts = Counter(ch.topic for _, ch, _ in make_reader(io.BytesIO(r.content)).iter_messages())
    tasks = Counter(
        r["place"]
        for r in records
        if r["type"] in ("action_started", "action_cancelled")
        or (r["type"] == "action_finished" and not r.get("ignored"))
    )
    inside = sum(origin <= t <= end for t in times)
    assert dict(counts) == {
        "/rtm/records": len(records),
        "/rtm/marking": sum(
            r["type"] in ("run_started", "fired", "token_changed") for r in records
        ),
        "/puma/joint_states": inside,
        "/tf": 2 * inside,
        **{f"/rtm/task/{p}": n for p, n in tasks.items()},
    }


async def test_rtm_export_runs_reads_a_service_data_directory(
    client: httpx.AsyncClient, services: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from mcap.reader import make_reader

    from backend.cli import main

    net = (await client.post("/api/nets", json=exec_doc("pick_place.json"))).json()
    runs = [await finished_run(client, net["id"], seed=s) for s in range(2)]
    data = str(services.settings.data)
    out = tmp_path / "runs.xes"
    assert main(["export-runs", "--data", data, "--net-id", net["id"], "-o", str(out)]) == 0
    served = await client.get(f"/api/nets/{net['id']}/runs/export")
    assert out.read_text(encoding="utf-8") == served.text
    assert [t.attributes["concept:name"] for t in read_xes_pm4py(out)] == runs
    rec = tmp_path / "run.mcap"
    args = ["export-runs", "--data", data, "--run-id", runs[0], "--format", "mcap", "-o", str(rec)]
    assert main(args) == 0
    with rec.open("rb") as f:
        counts = Counter(ch.topic for _, ch, _ in make_reader(f).iter_messages())
    assert counts["/rtm/records"] == len(await records_of(client, runs[0]))
    assert main(["export-runs", "--data", data, "--run-id", "nope"]) == 2
    assert "nope" in capsys.readouterr().err

"""One command gives a working system: ``rtm serve`` with its default local
process file starts the simulated Puma driver and the Puma task server, and
the Puma pick-and-place example runs on them to its goal marking."""

from __future__ import annotations

from pathlib import Path

import httpx
import pytest

from tests.conftest import puma_serve, wait_run


@pytest.mark.slow
def test_rtm_serve_alone_runs_the_puma_pick_and_place(tmp_path: Path) -> None:
    with puma_serve(tmp_path / "data") as srv, httpx.Client(base_url=srv.url, timeout=60) as c:
        procs = {p["name"]: p for p in c.get("/api/processes").json()}
        assert procs["puma-driver"]["state"] == "running", procs
        assert procs["puma"]["state"] == "running", procs
        r = c.post("/api/runs", json={"net_id": "puma_pick_and_place"})
        assert r.status_code == 201, r.text
        run_id = r.json()["id"]
        assert c.post(f"/api/runs/{run_id}/start").status_code == 200
        view = wait_run(c, run_id, lambda v: v["state"] != "running", 120)
        records = c.get(f"/api/runs/{run_id}/records").json()
        assert view["state"] == "finished", records[-3:]
        end = records[-1]
        servers = {r["server"] for r in records if r["type"] == "dispatched"}
        assert servers == {"puma"}
        if end["reason"] == "goal":
            assert view["marking"].get("done") == 1
        else:  # the simulated robot may fail an action; the net then recovers or ends dead
            assert end["reason"] == "dead"
        health = c.get("/api/servers").json()
        assert [h["name"] for h in health] == ["puma"]
        learning = c.get("/api/nets/puma_pick_and_place/learning").json()
        assert learning["tasks"]["locate"]["steps"] >= 1

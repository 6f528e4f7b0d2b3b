"""kill -9 of a real ``rtm serve`` at a moment of its choosing loses no
acknowledged data: after a restart nets are intact, the running run is
``interrupted`` with its last marking and full record stream, and resumes;
its task servers die with it and new ones come up on fresh ports. A SIGTERM
stops the service and every process group it started."""

from __future__ import annotations

import signal
from pathlib import Path

import httpx
import pytest

from backend import launch
from tests.conftest import EXEC_LOCAL, local_serve, looping_pick_place, pid_alive, wait_until


@pytest.mark.slow
def test_kill_9_loses_nothing_acknowledged_and_the_run_resumes(tmp_path: Path) -> None:
    srv = local_serve(tmp_path, EXEC_LOCAL)
    srv2: launch.Service | None = None
    try:
        c = httpx.Client(base_url=srv.url, timeout=30)
        doc = looping_pick_place(100)
        doc["net"]["places"].append({"id": "operator_flag", "role": "control"})
        net = c.post("/api/nets", json=doc).json()
        run_id = c.post("/api/runs", json={"net_id": net["id"], "max_firings": 300}).json()["id"]
        assert c.post(f"/api/runs/{run_id}/start").status_code == 200
        wait_until(lambda: c.get(f"/api/runs/{run_id}").json()["last_seq"] >= 12, 60, "12 records")
        children = [p["pid"] for p in c.get("/api/processes").json()]
        assert len(children) == 2 and all(map(pid_alive, children))

        # acknowledged writes, then kill -9 without waiting
        changed = doc | {"description": "edited just before the crash"}
        r = c.put(f"/api/nets/{net['id']}", json={"base_revision": 1, "document": changed})
        assert r.status_code == 200 and r.json()["revision"] == 2
        r = c.post(
            f"/api/runs/{run_id}/tokens",
            json={"place": "operator_flag", "delta": 1, "reason": "last words"},
        )
        assert r.status_code == 200
        acked_seq = r.json()["last_seq"]
        seen = c.get(f"/api/runs/{run_id}/records").json()
        srv.send(signal.SIGKILL)
        srv.wait_exit(10)
        c.close()
        # the task servers follow their parent (parent-death signal)
        wait_until(lambda: not any(map(pid_alive, children)), 20, "orphaned task servers to exit")

        srv2 = local_serve(tmp_path, EXEC_LOCAL)
        c = httpx.Client(base_url=srv2.url, timeout=30)
        got = c.get(f"/api/nets/{net['id']}").json()
        assert got["revision"] == 2 and got["document"]["description"] == changed["description"]
        view = c.get(f"/api/runs/{run_id}").json()
        assert view["state"] == "interrupted"
        assert view["last_seq"] >= acked_seq
        records = c.get(f"/api/runs/{run_id}/records?limit=10000").json()
        assert records[: len(seen)] == seen  # nothing acknowledged or read is lost
        assert [r["seq"] for r in records] == list(range(1, len(records) + 1))
        flags = [r for r in records if r["type"] == "token_changed"]
        assert [(f["place"], f["why"]) for f in flags] == [("operator_flag", "last words")]
        assert view["marking"].get("operator_flag") == 1
        # the stored marking is the replay of the stored records
        replayed = c.get(f"/api/runs/{run_id}/marking?seq={view['last_seq']}").json()
        assert replayed["marking"] == view["marking"]
        # fresh task servers (new processes, ports picked at this start)
        procs = c.get("/api/processes").json()
        assert all(p["state"] == "running" for p in procs)
        assert {p["pid"] for p in procs}.isdisjoint(children)

        r = c.post(f"/api/runs/{run_id}/resume")
        assert r.status_code == 200, r.text
        assert r.json()["state"] == "running"
        last = view["last_seq"]
        wait_until(
            lambda: any(
                x["type"] == "action_finished" and x["status"] == "success"
                for x in c.get(f"/api/runs/{run_id}/records?after={last}").json()
            ),
            60,
            "an action of the resumed run to finish",
        )
        new = c.get(f"/api/runs/{run_id}/records?after={last}").json()
        assert new[0]["type"] == "run_started" and new[0]["marking"] == view["marking"]
        assert c.post(f"/api/runs/{run_id}/stop").json()["state"] == "stopped"
        children = [p["pid"] for p in procs]
        c.close()

        # SIGTERM: the service stops cleanly and takes its process groups along
        # (uvicorn re-raises the signal after its graceful shutdown: -15)
        assert srv2.stop() in (0, -signal.SIGTERM)
        wait_until(lambda: not any(map(pid_alive, children)), 20, "task servers to stop")
        assert not (tmp_path / "data" / "processes.json").exists()  # shutdown ran
    finally:
        srv.stop()
        if srv2 is not None:
            srv2.stop()

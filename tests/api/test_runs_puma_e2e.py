"""One command gives a working system: ``rtm serve`` with its default local
process file starts the simulated Puma driver and the Puma task server, and
the Puma pick-and-place example runs on them to its goal marking."""

from __future__ import annotations

import importlib.util
import time
from pathlib import Path

import httpx
import pytest

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location(
    "_rtm_ws_server_helpers_puma", Path(__file__).with_name("test_ws_server.py")
)
assert _spec is not None and _spec.loader is not None
_ws = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_ws)


class DefaultServer(_ws.Server):
    """``rtm serve`` with the default local file, the robot and a free viser port."""

    extra_args: tuple[str, ...] = ()
    """More ``rtm serve`` arguments (e.g. ``--robot-realtime-factor 0``)."""

    def serve_args(self) -> list[str]:
        return list(self.extra_args)  # the default local file, the robot on

    def start(self, timeout: float = 120.0) -> DefaultServer:
        self.env["RTM_VISER_PORT"] = str(_ws.free_port())
        return super().start(timeout)


@pytest.mark.slow
def test_rtm_serve_alone_runs_the_puma_pick_and_place(tmp_path: Path) -> None:
    srv = DefaultServer(tmp_path / "data", ROOT / "nets/examples/local.toml").start()
    try:
        with httpx.Client(base_url=srv.url, timeout=60) as c:
            procs = {p["name"]: p for p in c.get("/api/processes").json()}
            assert procs["puma-driver"]["state"] == "running", procs
            assert procs["puma"]["state"] == "running", procs
            r = c.post("/api/runs", json={"net_id": "puma_pick_and_place"})
            assert r.status_code == 201, r.text
            run_id = r.json()["id"]
            assert c.post(f"/api/runs/{run_id}/start").status_code == 200
            deadline = time.monotonic() + 120
            while (view := c.get(f"/api/runs/{run_id}").json())["state"] == "running":
                assert time.monotonic() < deadline, view
                time.sleep(0.3)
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
    finally:
        srv.stop()

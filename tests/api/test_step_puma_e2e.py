"""Step-by-step execution of the Puma demo on the real system (paper
IV: "step-by-step execution is possible" by token insertion in special places).

``rtm serve`` with its default local process file (the simulated Puma driver
as fast as it goes, ``RTM_PUMA_REALTIME_FACTOR=0``, and the Puma task server),
a ``puma_pick_and_place`` run, which has no step place: the first step holds
the run, every step lets exactly one transition fire and the primitive
action that firing starts really runs on the robot's task server; an
operator token into ``start`` is recorded with its reason; resume runs the
net to its end. The real processes make the timing vary, so only what holds
for every interleaving is asserted.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.conftest import example_doc, puma_serve

STEPS = 3
_NET = example_doc("puma_pick_and_place.json")
_TASKS = {t["place"] for t in _NET["interpretation"]["primitive_tasks"]}
STARTS = {
    t["id"]: sorted(
        a["target"] for a in _NET["net"]["arcs"] if a["source"] == t["id"] and a["target"] in _TASKS
    )
    for t in _NET["net"]["transitions"]
}
"""transition -> the primitive-task places its firing puts a token into"""


def _records(c: httpx.Client, run_id: str) -> list[dict[str, Any]]:
    r = c.get(f"/api/runs/{run_id}/records", params={"limit": 10_000})
    assert r.status_code == 200, r.text
    return r.json()


def _until(
    c: httpx.Client, run_id: str, ok: Callable[[dict[str, Any], list[dict[str, Any]]], bool]
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    deadline = time.monotonic() + 90
    while True:
        view = c.get(f"/api/runs/{run_id}").json()
        records = _records(c, run_id)
        if ok(view, records):
            return view, records
        if time.monotonic() > deadline:
            pytest.fail(f"run {run_id} never got there: {view['state']}, {records[-4:]}")
        time.sleep(0.1)


def _fired(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [r for r in records if r["type"] == "fired"]


def _held(view: dict[str, Any]) -> bool:
    return view["state"] == "paused" and view["stepping"]


@pytest.mark.slow
def test_step_mode_on_the_puma_demo(tmp_path: Path) -> None:
    unpaced = {"RTM_PUMA_REALTIME_FACTOR": "0"}
    with (
        puma_serve(tmp_path / "data", env=unpaced) as srv,
        httpx.Client(base_url=srv.url, timeout=60) as c,
    ):
        procs = {p["name"]: p["state"] for p in c.get("/api/processes").json()}
        assert procs["puma-driver"] == procs["puma"] == "running", procs
        r = c.post("/api/runs", json={"net_id": "puma_pick_and_place"})
        assert r.status_code == 201, r.text
        run_id = r.json()["id"]
        assert c.post(f"/api/runs/{run_id}/start").status_code == 200

        # The first step holds the run (whatever it had reached) and grants one firing.
        r = c.post(f"/api/runs/{run_id}/step", json={"reason": "watch the robot"})
        assert r.status_code == 200, r.text
        records = _records(c, run_id)
        paused = [r for r in records if r["type"] == "paused"]
        assert [(p["who"], p["why"]) for p in paused] == [("api", "step mode")]
        grant = next(r for r in records if r["type"] == "step_granted")
        assert (grant["who"], grant["why"], grant["pending"]) == ("api", "watch the robot", 1)
        before = len([f for f in _fired(records) if f["seq"] < paused[0]["seq"]])

        for k in range(STEPS):
            if k:
                assert c.post(f"/api/runs/{run_id}/step").status_code == 200

            def spent(view: dict[str, Any], recs: list[dict[str, Any]], k: int = k) -> bool:
                if view["state"] == "finished":
                    return True
                stepped = [f for f in _fired(recs) if "step_pending" in f]
                if not _held(view) or view["step_pending"] or len(stepped) <= k:
                    return False
                # and the actions that firing started have finished on the robot
                after = [r for r in recs if r["seq"] > stepped[k]["seq"]]
                started = {r["request_id"] for r in after if r["type"] == "dispatched"}
                done = {r["request_id"] for r in after if r["type"] == "action_finished"}
                return started <= done

            view, records = _until(c, run_id, spent)
            if view["state"] == "finished":  # the goal (or a dead end) came within the steps
                break
            # exactly one firing per grant, none while held
            assert len(_fired(records)) == before + k + 1, _fired(records)[before:]
            stepped = [f for f in _fired(records) if "step_pending" in f]
            assert [f["step_pending"] for f in stepped] == [0] * (k + 1)
            # its primitive action went to the Puma task server and really ran there
            mine = [r for r in records if r["seq"] > stepped[k]["seq"]]
            sent = [r for r in mine if r["type"] == "dispatched"]
            assert sorted(r["place"] for r in sent) == STARTS[stepped[k]["transition"]]
            assert {r["server"] for r in sent} <= {"puma"}
            finished = {r["request_id"]: r for r in mine if r["type"] == "action_finished"}
            for d in sent:
                end = finished[d["request_id"]]
                assert not end.get("ignored") and end["status"] in {
                    "success",
                    "failure",
                    "error",
                }
                assert end["duration_s"] is not None and end["duration_s"] >= 0

        view = c.get(f"/api/runs/{run_id}").json()
        if view["state"] != "finished":
            # An operator token into the control place, with a reason, while held.
            start_before = view["marking"].get("start", 0)
            r = c.post(
                f"/api/runs/{run_id}/tokens",
                json={"place": "start", "delta": 1, "reason": "a second object"},
            )
            assert r.status_code == 200, r.text
            assert r.json()["marking"].get("start", 0) == start_before + 1
            changes = [r for r in _records(c, run_id) if r["type"] == "token_changed"]
            assert [(t["place"], t["delta"], t["who"], t["why"]) for t in changes] == [
                ("start", 1, "api", "a second object")
            ]
            r = c.post(f"/api/runs/{run_id}/resume", json={"reason": "run free"})
            assert r.status_code == 200, r.text
            view, records = _until(c, run_id, lambda v, _: v["state"] == "finished")
            (resumed,) = [r for r in records if r["type"] == "resumed"]
            assert resumed["why"] == "run free" and resumed["cleared_steps"] == 0

        records = _records(c, run_id)
        end = records[-1]
        assert end["type"] == "run_finished" and not view["stepping"]
        if end["reason"] == "goal":
            assert view["marking"].get("done") == 1
        else:  # the simulated robot may fail an action; the net then recovers or ends dead
            assert end["reason"] == "dead"
        assert {r["server"] for r in records if r["type"] == "dispatched"} == {"puma"}
        # the service's replay of the records gives the final marking
        replayed = c.get(f"/api/runs/{run_id}/marking", params={"seq": end["seq"]}).json()
        assert replayed["marking"] == view["marking"] == end["marking"]
        # a finished run cannot step: 409 naming the run
        r = c.post(f"/api/runs/{run_id}/step")
        assert r.status_code == 409
        assert r.json()["error"]["element"] == f"run {run_id}"
        assert "finished" in r.json()["error"]["message"]

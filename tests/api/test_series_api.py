"""Series of runs in the service (POST /api/series): N runs one after
another, the learner trained across them, stop, refusals, and a series that
goes on after a restart of the service."""

from __future__ import annotations

import asyncio
import itertools
from pathlib import Path
from typing import Any

import httpx
import pytest

from backend.api.app import create_app
from backend.learning import ActionLearner
from backend.services import Services, Settings
from tests.conftest import await_run, await_view, example_doc, net_doc, post_net, task

pytestmark = pytest.mark.anyio

EXEC = Path(__file__).resolve().parents[2] / "nets" / "examples" / "exec"

# One primitive task with a sure and an unsure alternative (eqs. 8-10 learn across runs).
GRIP = net_doc(
    "idle>go>grip>ok>held grip>ko>dropped",
    name="grip series",
    marking={"idle": 1},
    tasks=[task("grip", ("grip_soft", 0.5, 1.0), ("grip_firm", 0.9, 2.0), ok=["ok"], fail=["ko"])],
)


async def _stepped_series(c: httpx.AsyncClient, runs: int) -> str:
    """The id of a new series of ``runs`` simulated runs of exec/stepped.json."""
    net_id = await post_net(c, example_doc("exec/stepped.json"))
    body = {"net_id": net_id, "runs": runs, "options": {"backend": "simulated"}}
    r = await c.post("/api/series", json=body)
    assert r.status_code == 201, r.text
    return r.json()["id"]


async def _wait_current(
    c: httpx.AsyncClient, series_id: str, index: int, state: str = "running"
) -> str:
    """The id of run ``index`` of the series once it is ``state``."""

    def there(view: dict[str, Any]) -> bool:
        runs = view["run_list"]
        return len(runs) >= index and runs[index - 1]["state"] == state

    view = await await_view(c, f"/api/series/{series_id}", there, 20)
    return view["run_list"][index - 1]["id"]


async def test_a_series_makes_its_runs_one_after_another_and_the_learner_sees_each(
    client: httpx.AsyncClient,
) -> None:
    net_id = (await client.post("/api/nets", json=GRIP)).json()["id"]
    r = await client.post(
        "/api/series",
        json={"net_id": net_id, "runs": 6, "options": {"backend": "simulated", "seed": 40}},
    )
    assert r.status_code == 201, r.text
    created = r.json()
    assert created["state"] == "running" and created["runs"] == 6
    assert len(created["run_list"]) == 1  # the first run is made at once
    view = await await_view(client, f"/api/series/{created['id']}", {"finished"}, 20)
    assert view["finished"] == 6 and [x["index"] for x in view["run_list"]] == [1, 2, 3, 4, 5, 6]
    assert all(x["state"] == "finished" for x in view["run_list"])
    assert view["current"] == view["run_list"][-1]["id"]
    # one after another: each run was created after the previous one finished
    rows = [(await client.get(f"/api/runs/{x['id']}")).json() for x in view["run_list"]]
    for before, after in itertools.pairwise(rows):
        assert after["created_at"] >= before["updated_at"]
    # seeds s, s + 1, ... and the series noted on every run
    assert [x["options"]["seed"] for x in rows] == [40, 41, 42, 43, 44, 45]
    assert [x["options"]["series"] for x in rows] == [
        {"id": created["id"], "index": k, "of": 6} for k in range(1, 7)
    ]
    # the shared learner saw every run's outcome, in order (eqs. 8-10 replayed)
    ref = ActionLearner("grip", ["grip_soft", "grip_firm"], [1.0, 2.0], 0.5)
    for x in view["run_list"]:
        for rec in (await client.get(f"/api/runs/{x['id']}/records")).json():
            if rec["type"] == "action_finished":
                ref.update(rec["action"], rec["status"])
    task = (await client.get(f"/api/nets/{net_id}/learning")).json()["tasks"]["grip"]
    assert task["steps"] == 6
    assert [a["probability"] for a in task["actions"]] == list(ref.probabilities)
    listed = (await client.get("/api/series", params={"net_id": net_id})).json()
    assert [s["id"] for s in listed] == [created["id"]]
    assert (await client.get("/api/series", params={"state": "running"})).json() == []
    r = await client.post(f"/api/series/{created['id']}/stop")
    assert r.status_code == 409 and "already finished" in r.json()["error"]["message"]


async def test_stop_ends_the_series_and_its_current_run(client: httpx.AsyncClient) -> None:
    sid = await _stepped_series(client, 5)
    run_id = await _wait_current(client, sid, 1)
    view = (await client.post(f"/api/series/{sid}/stop", json={"reason": "enough"})).json()
    assert view["state"] == "stopped" and "enough" in view["message"]
    await await_run(client, run_id, {"stopped"})
    await asyncio.sleep(0.3)  # nothing more comes
    view = (await client.get(f"/api/series/{sid}")).json()
    assert [x["state"] for x in view["run_list"]] == ["stopped"]


async def test_an_operator_stopping_a_run_of_the_series_stops_the_series(
    client: httpx.AsyncClient,
) -> None:
    sid = await _stepped_series(client, 3)
    run_id = await _wait_current(client, sid, 1)
    await client.post(f"/api/runs/{run_id}/stop", json={"reason": "hand in the cell"})
    view = await await_view(client, f"/api/series/{sid}", {"stopped"}, 20)
    assert run_id in view["message"] and "stopped" in view["message"]
    assert len(view["run_list"]) == 1


async def test_bad_series_requests_are_4xx_naming_the_field(client: httpx.AsyncClient) -> None:
    net_id = (await client.post("/api/nets", json=GRIP)).json()["id"]
    r = await client.post("/api/series", json={"net_id": net_id, "runs": 0})
    assert r.status_code == 422 and "runs" in r.text
    r = await client.post("/api/series", json={"net_id": net_id, "runs": 2, "options": {"sed": 1}})
    assert r.status_code == 422 and "sed" in r.text
    r = await client.post("/api/series", json={"net_id": "nope", "runs": 2})
    assert r.status_code == 404 and "nope" in r.text
    r = await client.get("/api/series/nope")
    assert r.status_code == 404 and "nope" in r.text
    r = await client.post("/api/series/nope/stop")
    assert r.status_code == 404
    # a run the service refuses (an action without a task server) refuses the series
    r = await client.post("/api/series", json={"net_id": net_id, "runs": 2})
    assert r.status_code in (409, 422) and "grip_soft" in r.text
    failed = (await client.get("/api/series", params={"net_id": net_id})).json()
    assert [s["state"] for s in failed] == ["failed"]


async def test_a_series_goes_on_after_the_service_restarts(tmp_path: Path) -> None:
    """A graceful shutdown mid-series (SIGTERM) leaves the series running and
    its current run interrupted; the next start resumes that run from its
    stored marking and makes the rest."""
    data = tmp_path / "data"
    doc = example_doc("exec/stepped.json")
    first = Services.open(Settings(data=data, local_processes=None))
    async with httpx.AsyncClient(
        transport=httpx.ASGITransport(app=create_app(services=first)), base_url="http://127.0.0.1"
    ) as c:
        net_id = (await c.post("/api/nets", json=doc)).json()["id"]
        sid = (
            await c.post(
                "/api/series",
                json={"net_id": net_id, "runs": 3, "options": {"backend": "simulated"}},
            )
        ).json()["id"]
        one = await _wait_current(c, sid, 1)
        for _ in range(3):
            await c.post(f"/api/runs/{one}/step")
        two = await _wait_current(c, sid, 2)
        await c.post(f"/api/runs/{two}/step")  # run 2 is halfway when the service stops
        await await_run(c, two, lambda v: v["marking"] == {"m1": 1})
    await first.series.shutdown()
    await first.runs.shutdown()
    first.close()

    second = Services.open(Settings(data=data, local_processes=None))
    try:
        async with httpx.AsyncClient(
            transport=httpx.ASGITransport(app=create_app(services=second)),
            base_url="http://127.0.0.1",
        ) as c:
            view = (await c.get(f"/api/series/{sid}")).json()
            assert view["state"] == "running"
            assert [x["state"] for x in view["run_list"]] == ["finished", "interrupted"]
            assert second.series.recover() == [sid]
            await _wait_current(c, sid, 2)  # resumed, from its stored marking
            assert (await c.get(f"/api/runs/{two}")).json()["marking"] == {"m1": 1}
            for _ in range(2):
                await c.post(f"/api/runs/{two}/step")
            three = await _wait_current(c, sid, 3)
            for _ in range(3):
                await c.post(f"/api/runs/{three}/step")
            view = await await_view(c, f"/api/series/{sid}", {"finished"}, 20)
            assert [x["id"] for x in view["run_list"]] == [one, two, three]
            assert view["finished"] == 3
    finally:
        await second.series.shutdown()
        second.close()


async def test_the_learning_curve_is_what_each_dispatch_recorded_across_runs(
    client: httpx.AsyncClient,
) -> None:
    """GET /api/nets/{id}/learning/curve: one point per selection of the
    task, oldest run first, p and R_hat equal to eqs. 8-10 replayed on the
    outcomes before it, and a mark where each run starts."""
    net_id = (await client.post("/api/nets", json=GRIP)).json()["id"]
    sid = (
        await client.post(
            "/api/series",
            json={"net_id": net_id, "runs": 4, "options": {"backend": "simulated", "seed": 3}},
        )
    ).json()["id"]
    view = await await_view(client, f"/api/series/{sid}", {"finished"}, 20)
    curve = (await client.get(f"/api/nets/{net_id}/learning/curve", params={"task": "grip"})).json()
    runs = [x["id"] for x in view["run_list"]]
    assert [p["run_id"] for p in curve["points"]] == runs  # one grip per run
    assert curve["run_starts"] == [{"run_id": r, "point": i, "step": i} for i, r in enumerate(runs)]
    ref = ActionLearner("grip", ["grip_soft", "grip_firm"], [1.0, 2.0], 0.5)
    for pt, run_id in zip(curve["points"], runs, strict=True):
        assert pt["step"] == ref.steps
        assert list(pt["probabilities"].values()) == list(ref.probabilities)
        assert list(pt["estimates"].values()) == list(ref.estimates)
        (fin,) = [
            r
            for r in (await client.get(f"/api/runs/{run_id}/records")).json()
            if r["type"] == "action_finished"
        ]
        assert fin["action"] == pt["action"]
        ref.update(fin["action"], fin["status"])
    r = await client.get("/api/nets/nope/learning/curve", params={"task": "grip"})
    assert r.status_code == 404
    r = await client.get(f"/api/nets/{net_id}/learning/curve")
    assert r.status_code == 422 and "task" in r.text

"""Every operator refusal of a run is a 409 whose JSON names the run as its
element (the stop of a finished run and the start of a running one used to
carry only a message)."""

from __future__ import annotations

import asyncio

import httpx
import pytest

pytestmark = pytest.mark.anyio


async def test_stop_of_a_finished_run_names_the_run(client: httpx.AsyncClient) -> None:
    # fig1b: no primitive actions, two firings to its dead marking {p8}
    r = await client.post("/api/runs", json={"net_id": "fig1b", "backend": "simulated"})
    assert r.status_code == 201, r.text
    run = r.json()["id"]
    r = await client.post(f"/api/runs/{run}/start")
    assert r.status_code == 200, r.text
    for _ in range(200):
        view = (await client.get(f"/api/runs/{run}")).json()
        if view["state"] == "finished":
            break
        await asyncio.sleep(0.05)
    assert view["state"] == "finished" and view["marking"] == {"p8": 1}
    for op in ("stop", "start"):
        r = await client.post(f"/api/runs/{run}/{op}", json={})
        assert r.status_code == 409, r.text
        assert r.json()["error"]["element"] == f"run {run}", (op, r.text)


async def test_clearing_a_fence_that_does_not_exist_names_the_request(
    client: httpx.AsyncClient,
) -> None:
    doc = {
        "name": "one long action",
        "net": {
            "places": [
                {"id": "idle", "initial_tokens": 1},
                {"id": "work", "role": "primitive_task"},
            ],
            "transitions": [{"id": "go"}],
            "arcs": [{"source": "idle", "target": "go"}, {"source": "go", "target": "work"}],
        },
        "interpretation": {
            "primitive_tasks": [
                {"place": "work", "actions": [{"name": "a", "mean_duration_s": 60}]}
            ]
        },
    }
    net = (await client.post("/api/nets", json=doc)).json()["id"]
    run = (await client.post("/api/runs", json={"net_id": net, "backend": "simulated"})).json()[
        "id"
    ]
    # not live yet: the run is named
    r = await client.post(f"/api/runs/{run}/fences/clear", json={"reason": "checked the arm"})
    assert r.status_code == 409 and r.json()["error"]["element"] == f"run {run}", r.text
    assert (await client.post(f"/api/runs/{run}/start")).status_code == 200
    r = await client.post(
        f"/api/runs/{run}/fences/clear", json={"request_id": "nope", "reason": "checked"}
    )
    assert r.status_code == 409, r.text
    assert r.json()["error"]["element"] == "request_id nope"
    assert "not fenced" in r.json()["error"]["message"]
    r = await client.post(f"/api/runs/{run}/fences/clear", json={})
    assert r.status_code == 422 and "reason" in r.text
    # clearing every fence when there is none changes nothing
    r = await client.post(f"/api/runs/{run}/fences/clear", json={"reason": "sure"})
    assert r.status_code == 200 and r.json()["state"] == "running", r.text
    await client.post(f"/api/runs/{run}/stop", json={})

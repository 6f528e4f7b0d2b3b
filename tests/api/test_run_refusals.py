"""Every operator refusal of a run is a 409 whose JSON names the run as its
element (the stop of a finished run and the start of a running one used to
carry only a message)."""

from __future__ import annotations

import httpx
import pytest

from tests.conftest import await_run, net_doc, post_run, task

pytestmark = pytest.mark.anyio


async def test_stop_of_a_finished_run_names_the_run(client: httpx.AsyncClient) -> None:
    # fig1b: no primitive actions, two firings to its dead marking {p8}
    run = await post_run(client, "fig1b", start=True)
    view = await await_run(client, run, {"finished"})
    assert view["state"] == "finished" and view["marking"] == {"p8": 1}
    for op in ("stop", "start"):
        r = await client.post(f"/api/runs/{run}/{op}", json={})
        assert r.status_code == 409, r.text
        assert r.json()["error"]["element"] == f"run {run}", (op, r.text)


async def test_clearing_a_fence_that_does_not_exist_names_the_request(
    client: httpx.AsyncClient,
) -> None:
    doc = net_doc(
        "idle>go>work",
        name="one long action",
        marking={"idle": 1},
        tasks=[task("work", {"name": "a", "mean_duration_s": 60})],
    )
    run = await post_run(client, doc)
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

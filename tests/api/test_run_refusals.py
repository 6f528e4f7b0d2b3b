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

"""Helpers of the export and conformance tests: runs made through the service
(simulated actions), pm4py's reader."""

from __future__ import annotations

import asyncio
import json
from collections import Counter
from pathlib import Path
from typing import Any

import httpx

ROOT = Path(__file__).resolve().parents[2]
EXEC = ROOT / "nets" / "examples" / "exec"


def exec_doc(name: str) -> dict[str, Any]:
    return json.loads((EXEC / name).read_text(encoding="utf-8"))


async def finished_run(c: httpx.AsyncClient, net_id: str, **options: Any) -> str:
    """Create, start and wait for a simulated run of ``net_id`` to finish."""
    r = await c.post(
        "/api/runs", json={"net_id": net_id, "backend": "simulated", "time_scale": 0.0, **options}
    )
    assert r.status_code == 201, r.text
    run_id = r.json()["id"]
    assert (await c.post(f"/api/runs/{run_id}/start")).status_code == 200
    for _ in range(1000):
        view = (await c.get(f"/api/runs/{run_id}")).json()
        if view["state"] not in ("running", "created"):
            return run_id
        await asyncio.sleep(0.01)
    raise AssertionError(f"run {run_id} did not finish")


async def records_of(c: httpx.AsyncClient, run_id: str) -> list[dict[str, Any]]:
    return (await c.get(f"/api/runs/{run_id}/records", params={"limit": 10000})).json()


def read_xes_pm4py(path: Path) -> Any:
    """pm4py's reader (an implementation independent of ours), legacy log object."""
    import pm4py
    from pm4py.util import constants

    # pm4py advertises an optional faster backend with a UserWarning; the
    # default line-by-line reader is the one meant here.
    constants.SHOW_INTERNAL_WARNINGS = False
    return pm4py.read_xes(str(path), return_legacy_log_object=True)


def reliable_pick_place() -> dict[str, Any]:
    """pick_place.json with locate always succeeding, so every simulated run
    reaches the goal (a run left dead at a failed locate would not replay to
    the net's final marking, and rightly so)."""
    doc = exec_doc("pick_place.json")
    for task in doc["interpretation"]["primitive_tasks"]:
        for action in task["actions"]:
            action["reliability"] = 1.0
    return doc


OPERATOR_RECORDS = {"token_changed", "paused", "resumed", "step_granted", "stopped"}


def expected_events(records: list[dict[str, Any]]) -> Counter[tuple[str, str]]:
    """(activity, lifecycle) of every record that is an event, counted
    straight from the records (the mapping of docs/execution.md)."""
    action = {r["request_id"]: r["action"] for r in records if r["type"] == "dispatched"}
    out: Counter[tuple[str, str]] = Counter()
    for r in records:
        if r["type"] == "action_started":
            out[(action[r["request_id"]], "start")] += 1
        elif r["type"] == "action_finished" and not r.get("ignored"):
            out[(action[r["request_id"]], "complete")] += 1
        elif r["type"] == "action_cancelled":
            out[(action[r["request_id"]], "ate_abort")] += 1
        elif r["type"] == "fired":
            out[(r["transition"], "complete")] += 1
        elif r["type"] in OPERATOR_RECORDS:
            out[(f"operator:{r['type']}", "complete")] += 1
    return out

"""The Puma demo learns its best locate-object action (paper III.C, eqs. 8-10).

Runs the Puma pick-and-place net (nets/examples/puma_pick_and_place.json)
again and again on the simulated Puma and, after each run, prints the
selection probabilities p_i (eq. 9) of the three locate actions, which
average 1, 4 or 16 camera pictures. They share one learner per primitive
task, so p drifts towards the action of least J = 1 - R + rho C (eq. 5):
locate_avg4 (R 0.96 for cost 4, J 0.29; avg1: R 0.55, J 0.51; avg16: J 1.0).
It ends with the converged choice.

    rtm serve --robot-realtime-factor 0          # the Puma as fast as it goes
    python examples/puma_learning.py [--runs 30] [--first-seed 0] [--reset] [--json]

Service at $RTM_URL (default http://127.0.0.1:8000), token in $RTM_API_TOKEN.
The learned state is the service's (persisted in its data directory) and
every run continues it; ``--reset`` starts a fresh experiment first
(``DELETE /api/nets/puma_pick_and_place/learning``).
Exit 2 when the service or the net is missing or a run does not finish.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import Any

import httpx

NET_ID = "puma_pick_and_place"
TASK = "locate"
RUN_TIMEOUT_S = 300.0


def _fail(message: str) -> int:
    print(f"puma_learning: {message}", file=sys.stderr)
    return 2


def _wait(api: httpx.Client, run_id: str) -> dict[str, Any]:
    """The run's summary once it no longer runs.

    Polls the run list, which reads the store only; the single-run view also
    flushes the live run's pending records."""
    deadline = time.monotonic() + RUN_TIMEOUT_S
    while time.monotonic() < deadline:
        rows = api.get("/api/runs", params={"net_id": NET_ID}).json()
        row = next((r for r in rows if r["id"] == run_id), None)
        if row is not None and row["state"] not in ("created", "running"):
            return row
        time.sleep(0.1)
    raise TimeoutError(f"run {run_id} still running after {RUN_TIMEOUT_S:.0f} s")


def _locates(api: httpx.Client, run_id: str) -> list[list[str]]:
    """(action, status) of every locate action the run finished, in order."""
    records = api.get(f"/api/runs/{run_id}/records").json()
    return [
        [r["action"], r["status"]]
        for r in records
        if r["type"] == "action_finished" and r.get("place") == TASK and not r.get("ignored")
    ]


def _probabilities(api: httpx.Client) -> dict[str, float]:
    task = api.get(f"/api/nets/{NET_ID}/learning").json()["tasks"][TASK]
    return {a["name"]: a["probability"] for a in task["actions"]}


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--runs", type=int, default=30, help="runs to make (default 30)")
    ap.add_argument("--first-seed", type=int, default=0, help="seed of the first run (then +1)")
    ap.add_argument("--reset", action="store_true", help="forget what earlier runs learned")
    ap.add_argument("--json", action="store_true", help="one JSON document instead of text")
    args = ap.parse_args()
    if args.runs < 1:
        return _fail("--runs must be at least 1")
    if args.first_seed < 0:
        return _fail("--first-seed must be >= 0")
    token = os.environ.get("RTM_API_TOKEN")
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    url = os.environ.get("RTM_URL", "http://127.0.0.1:8000")
    runs = []
    with httpx.Client(base_url=url, headers=headers, timeout=60) as api:
        try:
            if api.get(f"/api/nets/{NET_ID}").status_code != 200:
                return _fail(f"the service at {url} has no net {NET_ID!r}")
        except httpx.HTTPError as err:
            return _fail(f"no service at {url}: {err}")
        if args.reset:
            r = api.delete(f"/api/nets/{NET_ID}/learning")
            if r.status_code != 200:
                return _fail(f"reset refused: {r.status_code} {r.text}")
        for i in range(args.runs):
            seed = args.first_seed + i
            r = api.post("/api/runs", json={"net_id": NET_ID, "seed": seed})
            if r.status_code != 201:
                return _fail(f"run {i + 1}: POST /api/runs -> {r.status_code} {r.text}")
            run_id = r.json()["id"]
            api.post(f"/api/runs/{run_id}/start").raise_for_status()
            try:
                row = _wait(api, run_id)
            except TimeoutError as err:
                return _fail(str(err))
            if row["state"] != "finished":
                return _fail(f"run {run_id} ended {row['state']}")
            p = _probabilities(api)
            entry = {"run_id": run_id, "seed": seed, "locates": _locates(api, run_id)}
            runs.append({**entry, "probabilities": p})
            if not args.json:
                tried = ", ".join(f"{a} {s}" for a, s in entry["locates"])
                shown = "  ".join(f"{name} {v:.3f}" for name, v in p.items())
                print(f"run {i + 1:3d}: {tried:<48} p: {shown}", flush=True)
        learned = api.get(f"/api/nets/{NET_ID}/learning").json()
    task = learned["tasks"][TASK]
    result = {"net_id": NET_ID, "rho": learned["rho"], "runs": runs, "task": task}
    if args.json:
        print(json.dumps(result))
    else:
        print(f"after {task['steps']} locate actions (rho = {learned['rho']:.4g}):")
        for a in task["actions"]:
            print(
                f"  {a['name']}: p={a['probability']:.3f} R_hat={a['estimate']:.3f} "
                f"(a priori R={a['reliability']}) trials={a['trials']} "
                f"J_hat={a['J_hat']:.3f} (a priori J={a['J']:.3f})"
            )
        print(f"converged choice: {task['best']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

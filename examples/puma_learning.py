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
import sys
import time
from collections.abc import Iterator

import httpx
from _cli import api_client, print_learned_actions, service_url  # beside this script

NET_ID = "puma_pick_and_place"
TASK = "locate"
RUN_TIMEOUT_S = 300.0  # per run of the series


def _fail(message: str) -> int:
    print(f"puma_learning: {message}", file=sys.stderr)
    return 2


def _finished_runs(
    api: httpx.Client, series_id: str, total: int
) -> Iterator[tuple[str, dict[str, float]]]:
    """(run id, p after it) of each run of the series, in order, as they finish.

    p after run k is what the learner held at run k + 1's first locate draw
    (the ``selection`` of its dispatch, via the learning curve), and after
    the last run the learner's state now; so each line is exact even when
    several runs finished between two looks."""
    deadline = time.monotonic() + RUN_TIMEOUT_S * total
    done = 0
    while done < total:
        if time.monotonic() > deadline:
            raise TimeoutError(
                f"series {series_id} not finished after {RUN_TIMEOUT_S * total:.0f} s"
            )
        view = api.get(f"/api/series/{series_id}").json()
        if view["state"] in ("stopped", "failed"):
            raise RuntimeError(f"series {series_id} {view['state']}: {view['message']}")
        run_list = view["run_list"]
        curve = api.get(f"/api/nets/{NET_ID}/learning/curve", params={"task": TASK}).json()
        first = {s["run_id"]: curve["points"][s["point"]] for s in curve["run_starts"]}
        while done < total and done < len(run_list) and run_list[done]["state"] == "finished":
            later = run_list[done + 1]["id"] if done + 1 < len(run_list) else None
            if later in first:
                p = first[later]["probabilities"]
            elif done + 1 == total and view["state"] == "finished":
                p = _probabilities(api)
            else:
                break  # the next run has not drawn its first locate yet
            yield run_list[done]["id"], p
            done += 1
        time.sleep(0.1)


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
    url = service_url()
    runs = []
    with api_client(timeout_s=60) as api:
        try:
            if api.get(f"/api/nets/{NET_ID}").status_code != 200:
                return _fail(f"the service at {url} has no net {NET_ID!r}")
        except httpx.HTTPError as err:
            return _fail(f"no service at {url}: {err}")
        if args.reset:
            r = api.delete(f"/api/nets/{NET_ID}/learning")
            if r.status_code != 200:
                return _fail(f"reset refused: {r.status_code} {r.text}")
        # The runs are one series of the service (POST /api/series): it makes
        # them one after another, and goes on if this script is stopped.
        r = api.post(
            "/api/series",
            json={"net_id": NET_ID, "runs": args.runs, "options": {"seed": args.first_seed}},
        )
        if r.status_code != 201:
            return _fail(f"POST /api/series -> {r.status_code} {r.text}")
        series_id = r.json()["id"]
        try:
            for i, (run_id, p) in enumerate(_finished_runs(api, series_id, args.runs)):
                entry = {
                    "run_id": run_id,
                    "seed": args.first_seed + i,
                    "locates": _locates(api, run_id),
                }
                runs.append({**entry, "probabilities": p})
                if not args.json:
                    tried = ", ".join(f"{a} {s}" for a, s in entry["locates"])
                    shown = "  ".join(f"{name} {v:.3f}" for name, v in p.items())
                    print(f"run {i + 1:3d}: {tried:<48} p: {shown}", flush=True)
        except (TimeoutError, RuntimeError) as err:
            return _fail(str(err))
        except KeyboardInterrupt:
            api.post(f"/api/series/{series_id}/stop", json={"reason": "puma_learning interrupted"})
            return _fail(f"interrupted: series {series_id} stopped")
        learned = api.get(f"/api/nets/{NET_ID}/learning").json()
    task = learned["tasks"][TASK]
    result = {"net_id": NET_ID, "rho": learned["rho"], "runs": runs, "task": task}
    if args.json:
        print(json.dumps(result))
    else:
        print(f"after {task['steps']} locate actions (rho = {learned['rho']:.4g}):")
        print_learned_actions(task["actions"], a_priori_j=True)
        print(f"converged choice: {task['best']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

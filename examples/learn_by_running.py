"""Learning by running (paper III.C): run a net whose primitive task has
alternative actions again and again, then read the learned estimates and
selection probabilities (eqs. 8-10) the runs share.

    python examples/learn_by_running.py [--runs 30] [--json]

Service at $RTM_URL, token in $RTM_API_TOKEN.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import httpx

NET = {
    "name": "grasp: rough or fine",
    "net": {
        "places": [
            {"id": "ready", "initial_tokens": 1},
            {"id": "grasp", "role": "primitive_task"},
            {"id": "held"},
            {"id": "dropped"},
        ],
        "transitions": [{"id": "t_go"}, {"id": "t_ok"}, {"id": "t_fail"}],
        "arcs": [
            {"source": "ready", "target": "t_go"},
            {"source": "t_go", "target": "grasp"},
            {"source": "grasp", "target": "t_ok"},
            {"source": "t_ok", "target": "held"},
            {"source": "grasp", "target": "t_fail"},
            {"source": "t_fail", "target": "dropped"},
        ],
    },
    "interpretation": {
        "primitive_tasks": [
            {
                "place": "grasp",
                "actions": [
                    {"name": "grasp_rough", "reliability": 0.4, "cost": 1.0},
                    {"name": "grasp_fine", "reliability": 0.9, "cost": 1.5},
                ],
                "success_transitions": ["t_ok"],
                "failure_transitions": ["t_fail"],
            }
        ]
    },
}


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    token = os.environ.get("RTM_API_TOKEN")
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    url = os.environ.get("RTM_URL", "http://127.0.0.1:8000")
    with httpx.Client(base_url=url, headers=headers, timeout=30) as api:
        net_id = api.post("/api/nets", json=NET).json()["id"]
        outcomes = []
        for seed in range(args.runs):
            run_id = api.post(
                "/api/runs", json={"net_id": net_id, "backend": "simulated", "seed": seed}
            ).json()["id"]
            api.post(f"/api/runs/{run_id}/start").raise_for_status()
            while api.get(f"/api/runs/{run_id}").json()["state"] == "running":
                time.sleep(0.01)
            outcomes += [
                (r["action"], r["status"])
                for r in api.get(f"/api/runs/{run_id}/records").json()
                if r["type"] == "action_finished"
            ]
        learned = api.get(f"/api/nets/{net_id}/learning").json()
    task = learned["tasks"]["grasp"]
    result = {"net_id": net_id, "outcomes": outcomes, "rho": learned["rho"], "task": task}
    if args.json:
        print(json.dumps(result))
    else:
        print(f"{args.runs} runs, rho = {learned['rho']:.3g}; best action: {task['best']}")
        for a in task["actions"]:
            print(
                f"  {a['name']}: p={a['probability']:.3f} R_hat={a['estimate']:.3f} "
                f"(a priori R={a['reliability']}) trials={a['trials']} J={a['J']:.3f}"
            )
    return 0


if __name__ == "__main__":
    from _cli import run_main  # examples/_cli.py, beside this script

    run_main(main, __file__)

"""Learning by running (paper III.C): run a net whose primitive task has
alternative actions again and again, then read the learned estimates and
selection probabilities (eqs. 8-10) the runs share.

    python examples/learn_by_running.py [--runs 30] [--json]

The net is nets/examples/exec/grasp_rough_or_fine.json. Service at
$RTM_URL, token in $RTM_API_TOKEN.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from _cli import api_client, print_learned_actions, run_main, wait_run  # beside this script

NET = Path(__file__).resolve().parents[1] / "nets/examples/exec/grasp_rough_or_fine.json"
RUN_TIMEOUT_S = 60.0


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    document = json.loads(NET.read_text(encoding="utf-8"))
    with api_client() as api:
        net_id = api.post("/api/nets", json=document).json()["id"]
        outcomes = []
        for seed in range(args.runs):
            run_id = api.post(
                "/api/runs", json={"net_id": net_id, "backend": "simulated", "seed": seed}
            ).json()["id"]
            api.post(f"/api/runs/{run_id}/start").raise_for_status()
            if wait_run(api, run_id, RUN_TIMEOUT_S) is None:
                raise TimeoutError(f"run {run_id} not finished after {RUN_TIMEOUT_S:g} s")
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
        print_learned_actions(task["actions"])
    return 0


if __name__ == "__main__":
    run_main(main, __file__)

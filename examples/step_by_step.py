"""Operator control with httpx: step a run, pause it, insert a token into a
control place with a reason, resume, and replay the marking at every step.

    python examples/step_by_step.py [--json]

Uses nets/examples/exec/stepped.json (every transition consumes a token of
the control place ``step``). Service at $RTM_URL, token in $RTM_API_TOKEN.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from _cli import api_client, run_main  # beside this script

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    document = json.loads((ROOT / "nets/examples/exec/stepped.json").read_text(encoding="utf-8"))
    with api_client() as api:
        net_id = api.post("/api/nets", json=document).json()["id"]
        run_id = api.post("/api/runs", json={"net_id": net_id, "backend": "simulated"}).json()["id"]
        api.post(f"/api/runs/{run_id}/start").raise_for_status()
        markings = []
        view = api.post(f"/api/runs/{run_id}/step").json()  # t0 fires
        markings.append(view["marking"])
        api.post(f"/api/runs/{run_id}/pause", json={"reason": "inspect"}).raise_for_status()
        view = api.post(
            f"/api/runs/{run_id}/tokens",
            json={"place": "step", "delta": 1, "reason": "operator lets t1 fire"},
        ).json()
        markings.append(view["marking"])  # paused: the token waits
        view = api.post(f"/api/runs/{run_id}/resume").json()  # t1 fires
        markings.append(view["marking"])
        view = api.post(f"/api/runs/{run_id}/step").json()  # t2 fires: goal
        markings.append(view["marking"])
        records = api.get(f"/api/runs/{run_id}/records").json()
        replay = [
            {
                "seq": r["seq"],
                "type": r["type"],
                "marking": api.get(f"/api/runs/{run_id}/marking", params={"seq": r["seq"]}).json()[
                    "marking"
                ],
            }
            for r in records
        ]
    result = {"run_id": run_id, "state": view["state"], "markings": markings, "replay": replay}
    if args.json:
        print(json.dumps(result))
    else:
        print(f"run {run_id}: {view['state']}")
        for step in replay:
            print(f"  {step['seq']:>3} {step['type']:<16} {step['marking']}")
    return 0


if __name__ == "__main__":
    run_main(main, __file__)

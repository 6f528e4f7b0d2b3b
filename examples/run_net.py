"""Create a net, run it to its end and read its results, with httpx.

    python examples/run_net.py [--net FILE] [--backend simulated|servers] [--json]

Talks to the service at $RTM_URL (default http://127.0.0.1:8000); when the
service has an API token, put it in $RTM_API_TOKEN.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from _cli import api_client, run_main, wait_run  # beside this script

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--net", default=str(ROOT / "nets/examples/exec/pick_place.json"))
    ap.add_argument("--backend", default="simulated", choices=["simulated", "servers"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=60.0, help="seconds to wait for the end")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args()

    with api_client() as api:
        document = json.loads(Path(args.net).read_text(encoding="utf-8"))
        net = api.post("/api/nets", json=document)
        net.raise_for_status()
        net_id = net.json()["id"]
        run = api.post(
            "/api/runs", json={"net_id": net_id, "backend": args.backend, "seed": args.seed}
        )
        if run.status_code != 201:
            print(f"cannot create the run: {run.json()['error']['message']}", file=sys.stderr)
            return 2
        run_id = run.json()["id"]
        api.post(f"/api/runs/{run_id}/start").raise_for_status()

        if wait_run(api, run_id, args.timeout, ("running", "paused")) is None:
            api.post(f"/api/runs/{run_id}/stop", json={"reason": "example timeout"})

        records, after = [], 0
        while page := api.get(f"/api/runs/{run_id}/records", params={"after": after}).json():
            records += page
            after = page[-1]["seq"]
        view = api.get(f"/api/runs/{run_id}").json()

    fired = [r["transition"] for r in records if r["type"] == "fired"]
    actions = [(r["action"], r["status"]) for r in records if r["type"] == "action_finished"]
    end = next((r for r in reversed(records) if r["type"] == "run_finished"), None)
    result = {
        "net_id": net_id,
        "run_id": run_id,
        "state": view["state"],
        "reason": end["reason"] if end else None,
        "marking": view["marking"],
        "last_seq": view["last_seq"],
        "fired": fired,
        "actions": actions,
    }
    if args.json:
        print(json.dumps(result))
    else:
        print(f"run {run_id} of net {net_id}: {view['state']} ({result['reason']})")
        print(f"  fired: {' '.join(fired)}")
        for name, status in actions:
            print(f"  action {name}: {status}")
        print(f"  final marking: {view['marking']}  ({view['last_seq']} records)")
    return 0


if __name__ == "__main__":
    run_main(main, __file__)

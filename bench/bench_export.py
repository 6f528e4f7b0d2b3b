"""Benchmark: exports of a long run (XES, CSV, MCAP) stream in constant memory.

Run from the repository root::

    python bench/bench_export.py                # 100,000 records
    python bench/bench_export.py --records 20000

A run of ``--records`` records (cycles of dispatched, action_started,
action_finished, fired, as the executor writes them) is stored in a fresh
SQLite store; each format is then exported through the service's
:class:`~backend.services.exports.RunExports` (store pages -> writer ->
bytes), timed, with its peak Python memory (tracemalloc) beside the peak
for a run a tenth as long: constant memory means the two are about equal.
Target: 100,000 records in < 5 s per format.

Peer (same run, same records): pm4py 2.7's ``write_xes`` of the same
events built as a pm4py EventLog in memory (its construction not timed),
when pm4py is installed (bench extras).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
import tracemalloc
from pathlib import Path

from _nets import path_arcs  # beside this file
from pydantic import JsonValue

from backend.services.exports import RunExports
from backend.services.runs import RunManager
from backend.store import Store

NET = {
    "name": "loop",
    "net": {
        "places": [{"id": "idle", "initial_tokens": 1}, {"id": "work", "role": "primitive_task"}],
        "transitions": [{"id": "t_go"}, {"id": "t_done"}],
        "arcs": path_arcs("idle", "t_go", "work", "t_done", "idle"),
    },
    "interpretation": {
        "primitive_tasks": [
            {
                "place": "work",
                "actions": [{"name": "spin", "location": "arm"}],
                "success_transitions": ["t_done"],
            }
        ]
    },
}


def records(n: int) -> list[dict[str, JsonValue]]:
    out: list[dict[str, JsonValue]] = [
        {"seq": 1, "t": 0.0, "type": "run_started", "run_id": "r", "net": "loop", "seed": 0,
         "marking": {"idle": 1}, "accepted_conflicts": [], "t_unix_origin": 1.8e9},
    ]  # fmt: skip
    k = 0
    while len(out) < n:
        seq, t, rid = len(out) + 1, len(out) * 1e-3, f"r:{k}"
        out += [
            {"seq": seq, "t": t, "type": "fired", "transition": "t_go", "consumed": [], "events": [], "unused_events": []},
            {"seq": seq + 1, "t": t, "type": "dispatched", "place": "work", "action": "spin", "server": "arm", "request_id": rid, "parameters": {}},
            {"seq": seq + 2, "t": t, "type": "action_started", "place": "work", "request_id": rid},
            {"seq": seq + 3, "t": t, "type": "action_finished", "place": "work", "request_id": rid, "action": "spin", "status": "success", "cost": 1.0, "duration_s": 0.001},
            {"seq": seq + 4, "t": t, "type": "fired", "transition": "t_done", "consumed": [rid], "events": [], "unused_events": []},
        ]  # fmt: skip
        k += 1
    return out[:n]


def store_run(store: Store, n: int) -> str:
    row = store.create_run("loop", 1, {"idle": 1}, {"seed": 0, "policy": "first"})
    recs = records(n)
    for i in range(0, n, 10_000):
        store.append_records(row.id, recs[i : i + 10_000], {"idle": 1})
    return row.id


def measure(exports: RunExports, run_id: str, fmt: str) -> tuple[float, int]:
    """Seconds and bytes of one export (tracemalloc off: it slows allocations)."""
    t0 = time.perf_counter()
    size = sum(len(c) for c in exports.run(run_id, fmt).chunks)  # type: ignore[arg-type]
    return time.perf_counter() - t0, size


def peak_memory(exports: RunExports, run_id: str, fmt: str) -> int:
    """Peak Python memory (bytes) of one export."""
    tracemalloc.start()
    for _ in exports.run(run_id, fmt).chunks:  # type: ignore[arg-type]
        pass
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak


def pm4py_peer(n: int, path: Path) -> float | None:
    try:
        import pandas as pd
        import pm4py
        from pm4py.util import constants
    except ImportError:
        return None
    constants.SHOW_INTERNAL_WARNINGS = False
    rows = []
    for r in records(n):
        if r["type"] in ("action_started", "action_finished", "fired"):
            name = r.get("transition") or "spin"
            life = "start" if r["type"] == "action_started" else "complete"
            rows.append({"case:concept:name": "r", "concept:name": name, "lifecycle:transition": life,
                         "time:timestamp": pd.Timestamp(1.8e9 + r["t"], unit="s", tz="UTC")})  # fmt: skip
    log = pm4py.convert_to_event_log(pd.DataFrame(rows))
    t0 = time.perf_counter()
    pm4py.write_xes(log, str(path))
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--records", type=int, default=100_000)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        store = Store(Path(tmp) / "rtm.sqlite3")
        store.create_net(NET, net_id="loop")
        big = store_run(store, args.records)
        small = store_run(store, args.records // 10)
        exports = RunExports(RunManager(store))
        print(f"load average {os.getloadavg()[0]:.2f}; {args.records:,} records")
        for fmt in ("xes", "csv", "mcap"):
            dt, size = measure(exports, big, fmt)
            peak, peak_small = peak_memory(exports, big, fmt), peak_memory(exports, small, fmt)
            print(
                f"  {fmt:<4} {dt:6.2f} s  {size / 1e6:7.1f} MB  {args.records / dt:9,.0f} records/s  "
                f"peak {peak / 1e6:5.1f} MB (a tenth as long: {peak_small / 1e6:5.1f} MB)"
            )
            if fmt == "xes":
                xes_dt = dt
        peer = pm4py_peer(args.records, Path(tmp) / "peer.xes")
        if peer is not None:
            print(
                f"  peer pm4py write_xes of the same events: {peer:6.2f} s (rtm xes {peer / xes_dt:.1f}x faster)"
            )
        print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()

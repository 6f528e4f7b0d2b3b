"""Full qualitative report (``rtm analyze``) on the Model Checking Contest nets.

Target: every net in ../shared/reference/mcc, up to about 3 million
reachable markings, gets its full report in under 2 minutes, in one process.
Each net runs in a fresh subprocess so that peak memory (max RSS) is per net.

    python bench/bench_report.py            # all MCC nets, largest last
    python bench/bench_report.py --only Kanban-PT-00005 Philosophers-PT-000010
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MCC = ROOT.parent / "shared" / "reference" / "mcc"
TARGET_S = 120.0

# The child runs `rtm analyze FILE --json` and reports its own peak RSS.
_CHILD = """
import resource, sys
from backend.cli import main
code = main(["analyze", sys.argv[1], "--json"])
print("MAXRSS_KB=%d" % resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)
sys.exit(code)
"""


def run_one(path: Path, timeout_s: float) -> dict:
    """Analyse one net in a child process; wall time and the child's own max RSS."""
    start = time.perf_counter()
    proc = subprocess.Popen(
        [sys.executable, "-c", _CHILD, str(path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        stdout, stderr = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        return {"net": path.stem, "seconds": timeout_s, "status": "timeout"}
    wall = time.perf_counter() - start
    rss_kb = int(stderr.rsplit("MAXRSS_KB=", 1)[-1]) if "MAXRSS_KB=" in stderr else 0
    out = {
        "net": path.stem,
        "seconds": round(wall, 2),
        "exit": proc.returncode,
        "max_rss_mib": round(rss_kb / 1024, 1),
    }
    if proc.returncode in (0, 3):
        r = json.loads(stdout)
        out.update(
            markings=r.get("reachable_markings"),
            bounded=r.get("bounded"),
            live=r.get("live"),
            reversible=r.get("reversible"),
            partial=r.get("partial"),
        )
    else:
        out["error"] = stderr.strip()[-200:]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--only", nargs="*", help="net names (file stems) to run")
    ap.add_argument("--timeout", type=float, default=300.0)
    args = ap.parse_args()
    if not MCC.is_dir():
        sys.exit(f"the MCC reference nets are missing: expected {MCC}")
    paths = sorted(MCC.glob("*.pnml"), key=lambda p: p.stat().st_size)
    if args.only:
        paths = [p for p in paths if p.stem in set(args.only)]
    rows = []
    print(f"{'net':<36} {'markings':>10} {'seconds':>8} {'MiB':>7}  verdict")
    for p in paths:
        row = run_one(p, args.timeout)
        rows.append(row)
        ok = row.get("exit") == 0 and row["seconds"] < TARGET_S
        print(
            f"{row['net']:<36} {row.get('markings')!s:>10} {row['seconds']:>8} "
            f"{row.get('max_rss_mib', '-')!s:>7}  {'ok' if ok else 'MISSED: ' + str(row.get('error') or row.get('status') or row.get('exit'))}",
            flush=True,
        )
    worst = max(rows, key=lambda r: r["seconds"])
    print(f"\nslowest: {worst['net']} {worst['seconds']} s (target < {TARGET_S:.0f} s each)")


if __name__ == "__main__":
    main()

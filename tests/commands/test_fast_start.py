"""``rtm analyze`` of a tiny net starts light: the modules a fresh process has
loaded after the whole command are listed, and the heavy ones (the compiler,
scipy, the service stack, the GSPN engine) must not be among them; nor does
it start a thread (the report's parts run aside only on large nets), and
OpenBLAS is asked for one thread before numpy loads. Speed itself is
measured in bench/bench_engine.py; this keeps it from regressing by an
import."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from tests.conftest import ROOT

# Loaded only when a net needs them (a big state space, a GSPN, linear
# programming, the service), never for the report of a tiny net.
HEAVY = (
    "numba",
    "llvmlite",
    "scipy",
    "fastapi",
    "starlette",
    "uvicorn",
    "httpx",
    "websockets",
    "backend.api",
    "backend.services",
    "backend.executor",
    "backend.store",
    "backend.analysis.explore_numba",
    "backend.analysis.gspn",
    "backend.analysis.gspn_space",
    "backend.analysis.ctmc",
    # nor what a structurally bounded net (mutex is one) has no use for
    "backend.analysis.coverability",
    "backend.analysis.flow_basis",
)

_CHILD = """
import contextlib, io, json, os, sys, threading
from backend.cli import main
before = sorted(sys.modules)
started = []
_start = threading.Thread.start
threading.Thread.start = lambda self: (started.append(self.name), _start(self))[1]
out = io.StringIO()
with contextlib.redirect_stdout(out):
    code = main(["analyze", sys.argv[1], "--json"])
print(json.dumps({"code": code, "report": json.loads(out.getvalue()), "modules": sorted(sys.modules),
                  "before": before, "threads": started,
                  "blas": os.environ.get("OPENBLAS_NUM_THREADS")}))
"""


def test_analyze_of_a_tiny_net_loads_no_heavy_module() -> None:
    net = ROOT / "nets" / "examples" / "mutex.json"
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    done = subprocess.run(
        [sys.executable, "-c", _CHILD, str(net)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
        check=True,
        env=env,
    )
    result = json.loads(done.stdout)
    assert result["code"] == 0
    # each process idle, waiting or critical (3 x 3), never both critical: 8
    assert result["report"]["reachable_markings"] == 8
    loaded = set(result["modules"])
    heavy = sorted(m for m in loaded if any(m == h or m.startswith(h + ".") for h in HEAVY))
    assert heavy == []
    assert result["threads"] == []
    # the entry point itself loads no numpy, so the thread count is set in time
    assert "numpy" not in result["before"] and result["blas"] == "1"
    # the check itself sees what it should: the report's own engine is there
    assert "backend.analysis.report" in loaded and "numpy" in loaded

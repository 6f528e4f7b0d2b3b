"""Benchmark: the whole ``rtm analyze`` process against the machine's limits.

Each figure is one fresh ``rtm analyze FILE --json`` process (wall time and
the child's own peak RSS), beside its peer measured in the same run:

* philosophers N=12 (531,441 markings) against the packed C BFS in
  ``../shared/limits/`` (compiled here with gcc, run on the same N, best of
  the runs before and after), and on the numba kernel (``RTM_NATIVE=0``);
* philosophers N=14 (4,782,969 markings), whole report;
* a ring of N places and transitions with one token (N markings);
* a 2-philosopher net (9 markings) against the bare interpreter start
  (``python -c pass``): the start-up cost;
* philosophers N=12 again with ``RTM_THREADS=1`` (the report's parts one
  after another, see backend/analysis/parallel.py) and ``RTM_THREADS=2``
  (threads whatever the load; the default uses them only while the load
  average leaves a core free): what the second core gives (``--serial``
  adds the same for the ring and N=14). With threads, ``rtm analyze`` also
  starts the search of a JSON file before the document layer loads
  (backend/analysis/early_search.py), so the serial figure is the one
  without that head start.

The philo2, philo12 and C BFS figures are the least of ``--repeat`` rounds
(each round runs each once, interleaved); the numba run first fills numba's
on-disk cache, so its figure is a warm run. The load average is printed
beside the figures, since the machine is shared.

    python bench/bench_engine.py                 # all
    python bench/bench_engine.py --ring 100000 --skip-n14
    python bench/bench_engine.py --serial        # threaded and serial, every net
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
LIMITS = ROOT.parent / "shared" / "limits" / "bfs_philo_packed.c"
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT))


SERIAL = {"RTM_THREADS": "1"}  # every part of the report in the calling thread
THREADS = {"RTM_THREADS": "2"}  # a thread for each part that is worth one, whatever the load


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def _write_nets(folder: Path, ring_n: int) -> None:
    from netgen import philosophers

    from backend.petri.document import NetDocument
    from backend.petri.io import save_net_file
    from backend.petri.net import Arc, PetriNet, Place, Transition

    out = _net_paths(folder, ring_n)
    for n in (2, 12, 14):
        save_net_file(NetDocument(name=f"philo{n}", net=philosophers(n)), out[f"philo{n}"])
    ring = PetriNet(
        places=[Place(id=f"p{i}", initial_tokens=int(i == 0)) for i in range(ring_n)],
        transitions=[Transition(id=f"t{i}") for i in range(ring_n)],
        arcs=[
            a
            for i in range(ring_n)
            for a in (
                Arc(source=f"p{i}", target=f"t{i}"),
                Arc(source=f"t{i}", target=f"p{(i + 1) % ring_n}"),
            )
        ],
    )
    save_net_file(NetDocument(name="ring", net=ring), out["ring"])


def _net_paths(folder: Path, ring_n: int) -> dict[str, Path]:
    return {
        **{f"philo{n}": folder / f"philo{n}.json" for n in (2, 12, 14)},
        "ring": folder / f"ring{ring_n}.json",
    }


def _timed(
    argv: list[str], timeout_s: float, env: dict[str, str] | None = None
) -> tuple[float, float, float, int, str]:
    """(wall s, CPU s, peak RSS MiB, exit code, stdout) of one child process.

    The child's own resource usage comes from wait4 (its CPU and peak RSS,
    whatever it does at exit: ``rtm analyze`` ends with os._exit); its
    output goes to temporary files, so no pipe ever holds it back.
    """
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        start = time.perf_counter()
        proc = subprocess.Popen(
            argv, stdout=out, stderr=err, env=None if env is None else {**os.environ, **env}
        )
        timer = threading.Timer(timeout_s, proc.kill)
        timer.start()
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - start
        expired = not timer.is_alive()
        timer.cancel()
        proc.returncode = os.waitstatus_to_exitcode(status)  # reaped here, not by Popen
        if expired:
            return float("inf"), float("inf"), float("nan"), -1, ""
        out.seek(0)
        cpu = usage.ru_utime + usage.ru_stime
        return wall, cpu, usage.ru_maxrss / 1024, proc.returncode, out.read()


def _rtm(
    path: Path, timeout_s: float, env: dict[str, str] | None = None
) -> tuple[float, float, float, int]:
    """The ``rtm analyze FILE --json`` program as a user runs it (``python -m
    backend.cli``, the console script's code)."""
    wall, cpu, rss, code, _ = _timed(
        [sys.executable, "-m", "backend.cli", "analyze", str(path), "--json"], timeout_s, env
    )
    return wall, cpu, rss, code


def _c_bfs_exe(work: Path) -> Path | None:
    """The packed C BFS of ../shared/limits/, compiled here (None without gcc)."""
    gcc = shutil.which("gcc")
    if gcc is None or not LIMITS.exists():
        return None
    exe = work / "bfs_packed"
    subprocess.run([gcc, "-O2", "-o", str(exe), str(LIMITS)], check=True)
    return exe


def _c_bfs(exe: Path, n: int) -> tuple[float, float, float, int]:
    wall, cpu, rss, code, out = _timed([str(exe), str(n)], 120)
    return wall, cpu, rss, (code if "markings=" in out else -1)


_SPIN = "x = 0\nfor i in range(3_000_000): x += i"


def _second_core() -> float:
    """Wall of two CPU-bound processes started together over one alone: 1.0
    when both cores are free, 2.0 when other work holds one; the threaded
    figures gain from the second core only as far as it is free."""
    argv = [sys.executable, "-c", _SPIN]
    one = min(_timed(argv, 60)[0] for _ in range(2))
    start = time.perf_counter()
    procs = [subprocess.Popen(argv) for _ in range(2)]
    for p in procs:
        p.wait()
    return (time.perf_counter() - start) / one


def _best(runs: list[tuple[float, float, float, int]]) -> tuple[float, float, float]:
    """(least wall, least CPU, largest peak RSS) over repeated runs."""
    return min(r[0] for r in runs), min(r[1] for r in runs), max(r[2] for r in runs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--ring", type=int, default=100_000, help="ring size (places = transitions)")
    ap.add_argument("--skip-n14", action="store_true")
    ap.add_argument(
        "--serial",
        action="store_true",
        help="also run the ring and philo14 with RTM_THREADS=1 and =2 (philo12 always is)",
    )
    ap.add_argument(
        "--repeat",
        type=int,
        default=3,
        help="rounds of the philo2 / philo12 / C BFS figures, interleaved; the least wall "
        "and the least CPU are shown (default 3)",
    )
    ap.add_argument("--timeout", type=float, default=300.0)
    ap.add_argument("--write-nets", metavar="DIR", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.write_nets:
        _write_nets(Path(args.write_nets), args.ring)
        return
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        # Written by a child process: a net of 100,000 places is hundreds of
        # MiB of Python objects, and every rtm process forked from a parent
        # that held them would count them in its peak RSS until its exec.
        writer = [sys.executable, str(Path(__file__).resolve()), "--write-nets", str(work)]
        subprocess.run([*writer, "--ring", str(args.ring)], check=True)
        nets = _net_paths(work, args.ring)
        exe = _c_bfs_exe(work)
        print(f"load before: {_load()}; two busy processes at once: {_second_core():.2f}x one")
        _rtm(nets["philo2"], args.timeout)  # warms the page cache: every figure below is warm
        _rtm(nets["philo12"], args.timeout)
        rounds: dict[str, list[tuple[float, float, float, int]]] = {}
        for _ in range(max(1, args.repeat)):
            # Each round runs every figure once, so that a burst of load on the
            # shared machine falls on one round of each rather than on one figure.
            for key, run in (
                ("bare", lambda: _timed([sys.executable, "-c", "pass"], 60)[:4]),
                ("philo2", lambda: _rtm(nets["philo2"], args.timeout)),
                ("c", lambda: _c_bfs(exe, 12) if exe is not None else None),
                ("philo12", lambda: _rtm(nets["philo12"], args.timeout)),
                # every part of the report in one thread, and threads whatever the
                # load: what the second core gives (the default asks the load)
                ("serial", lambda: _rtm(nets["philo12"], args.timeout, SERIAL)),
                ("threads", lambda: _rtm(nets["philo12"], args.timeout, THREADS)),
            ):
                result = run()
                if result is not None:
                    rounds.setdefault(key, []).append(result)
        bare, bare_cpu, _ = _best(rounds["bare"])
        tiny, tiny_cpu, tiny_rss = _best(rounds["philo2"])
        print(
            f"tiny net (philo2) whole process: {tiny:.3f} s wall, {tiny_cpu:.3f} s CPU, "
            f"{tiny_rss:.0f} MiB; python -c pass {bare:.3f} s wall, {bare_cpu:.3f} s CPU"
        )
        p12, p12_cpu, p12_rss = _best(rounds["philo12"])
        if "c" in rounds:
            c_wall, c_cpu, _ = _best(rounds["c"])
            ratio = (
                f"{p12 / c_wall:.1f}x wall, {p12_cpu / c_cpu:.1f}x CPU of the packed C BFS "
                f"({c_wall:.3f} s wall, {c_cpu:.3f} s CPU)"
            )
        else:
            ratio = "no gcc: no C peer"
        print(
            f"philo12 whole process: {p12:.3f} s wall, {p12_cpu:.3f} s CPU, {p12_rss:.0f} MiB; {ratio}"
        )
        se, se_cpu, se_rss = _best(rounds["serial"])
        th, th_cpu, _ = _best(rounds["threads"])
        print(
            f"philo12 whole process, serial (RTM_THREADS=1): {se:.3f} s wall, {se_cpu:.3f} s CPU, "
            f"{se_rss:.0f} MiB; threads forced (RTM_THREADS=2): {th:.3f} s wall, "
            f"{th_cpu:.3f} s CPU; forced/serial wall {th / se:.2f}"
        )
        # The same process on the numba kernel (the fallback without the C library).
        _rtm(nets["philo12"], args.timeout, {"RTM_NATIVE": "0"})  # warm numba's cache
        nb, nb_cpu, nb_rss, _ = _rtm(nets["philo12"], args.timeout, {"RTM_NATIVE": "0"})
        print(
            f"philo12 whole process, numba kernel (RTM_NATIVE=0): {nb:.3f} s wall, "
            f"{nb_cpu:.3f} s CPU, {nb_rss:.0f} MiB"
        )
        big = [(f"ring {args.ring}", "ring")] + ([] if args.skip_n14 else [("philo14", "philo14")])
        for label, key in big:
            wall, cpu, rss, code = _rtm(nets[key], args.timeout)
            print(
                f"{label} whole report: {wall:.3f} s wall, {cpu:.3f} s CPU, {rss:.0f} MiB, exit {code}"
            )
            if args.serial:
                se, se_cpu, se_rss, code = _rtm(nets[key], args.timeout, SERIAL)
                th, th_cpu, th_rss, code = _rtm(nets[key], args.timeout, THREADS)
                print(
                    f"{label} whole report, serial (RTM_THREADS=1): {se:.3f} s wall, "
                    f"{se_cpu:.3f} s CPU, {se_rss:.0f} MiB; threads forced (RTM_THREADS=2): "
                    f"{th:.3f} s wall, {th_cpu:.3f} s CPU, {th_rss:.0f} MiB, exit {code}; "
                    f"forced/serial wall {th / se:.2f}"
                )
        print(f"load after: {_load()}; two busy processes at once: {_second_core():.2f}x one")


if __name__ == "__main__":
    main()

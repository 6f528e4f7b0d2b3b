"""Benchmark: steady state of the Kanban GSPN (Ciardo and Tilgner 1996).

The Kanban net of the MCC (Kanban-PT-0000N: 16 places, 16 transitions, N
kanbans per cell) with the classic rates of Ciardo and Tilgner 1996 as given
in the PRISM benchmark suite (kanban.sm: in 1.0, out 0.9, synch 0.4 and 0.5,
back 0.3, redo 0.36/0.42/0.39/0.33, ok 0.84/0.98/0.91/0.77), mapped onto the
MCC names by structure: the MCC net runs cell 4 -> cells 2, 3 -> cell 1, so
PRISM's cell 1 is MCC cell 4 and PRISM's cell 4 is MCC cell 1.

Run: ``python bench/bench_gspn.py [N ...] [--no-peer]``. For each N it builds
the tangible state space, solves the steady state with rtm's solver and with
plain power iteration (the peer) to the same residual ||pi Q||_1, and prints
times, peak memory and the ratio. When the MCC file can be loaded (PNML
loader present) its structure is compared with the generated net.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from backend.petri.document import NetDocument, document_from_dict  # noqa: E402

TANGIBLE = {1: 160, 2: 4600, 3: 58400, 4: 454475, 5: 2546432}

BACK_RATE = 0.3
"""Every cell's ``back``: a part sent to be redone returns to the machine."""

CELL_RATES = {4: (0.36, 0.84), 2: (0.42, 0.98), 3: (0.39, 0.91), 1: (0.33, 0.77)}
"""MCC cell -> its (redo, ok) rates."""


def _cell(c: int) -> list[tuple[str, list[str], list[str], float]]:
    # A cell's machine Pm: a part is redone (to Pback, back again) or ok (to Pout).
    redo, ok = CELL_RATES[c]
    return [
        (f"tredo{c}", [f"Pm{c}"], [f"Pback{c}"], redo),
        (f"tok{c}", [f"Pm{c}"], [f"Pout{c}"], ok),
        (f"tback{c}", [f"Pback{c}"], [f"Pm{c}"], BACK_RATE),
    ]


# (transition, inputs, outputs, rate) in MCC names, in the MCC's order.
_KANBAN = [
    ("tin4", ["P4"], ["Pm4"], 1.0),
    *_cell(4),
    ("tsynch4_23", ["P2", "Pout4", "P3"], ["P4", "Pm3", "Pm2"], 0.4),
    *_cell(2),
    *_cell(3),
    ("tsynch1_23", ["Pout2", "Pout3", "P1"], ["P3", "Pm1", "P2"], 0.5),
    *_cell(1),
    ("tout1", ["Pout1"], ["P1"], 0.9),
]
KANBAN_RATES = {t: r for t, _, _, r in _KANBAN}


def kanban_document(n: int) -> NetDocument:
    """The Kanban GSPN with N kanbans per cell and the classic rates."""
    places = [
        {"id": f"{kind}{c}", "initial_tokens": n if kind == "P" else 0}
        for c in (1, 2, 3, 4)
        for kind in ("Pm", "Pback", "Pout", "P")
    ]
    arcs: list[dict[str, Any]] = []
    for t, ins, outs, _ in _KANBAN:
        arcs += [{"source": p, "target": t} for p in ins]
        arcs += [{"source": t, "target": p} for p in outs]
    return document_from_dict(
        {
            "name": f"Kanban-{n}",
            "net": {
                "places": places,
                "transitions": [{"id": t} for t, *_ in _KANBAN],
                "arcs": arcs,
            },
            "timing": {"transitions": {t: {"rate_per_s": r} for t, _, _, r in _KANBAN}},
        }
    )


def _structure(doc: NetDocument) -> set[tuple[str, str, int]]:
    return {(a.source, a.target, a.weight) for a in doc.net.arcs}


def check_against_mcc(n: int) -> str:
    path = ROOT / ".." / "shared" / "reference" / "mcc" / "Kanban-PT-00005.pnml"
    try:
        from backend.petri.io import load_net_file

        mcc = load_net_file(path)
    except Exception as err:  # loader not there yet, or the file is missing
        return f"MCC structure check skipped ({type(err).__name__}: {err})"
    ours = kanban_document(5)
    same = _structure(mcc) == _structure(ours) and {
        p.id: p.initial_tokens for p in mcc.net.places
    } == {p.id: p.initial_tokens for p in ours.net.places}
    return (
        f"MCC Kanban-PT-00005 structure {'matches' if same else 'DIFFERS from'} the generated net"
    )


def _peak_rss_gib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20


def _cpu() -> float:
    """User + system CPU seconds of this process: on a shared machine it is
    closer to the unloaded wall time than the wall clock is."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def run(n: int, peer: bool, tol: float) -> None:
    from backend.analysis.ctmc import power_iteration, residual, steady_state
    from backend.analysis.gspn import tangible_ctmc

    t0, c0 = time.perf_counter(), _cpu()
    ctmc = tangible_ctmc(kanban_document(n))
    t1, c1 = time.perf_counter(), _cpu()
    n_t = ctmc.n_tangible
    ok = "ok" if TANGIBLE.get(n) in (None, n_t) else f"WRONG (expected {TANGIBLE[n]})"
    print(
        f"N={n}: {n_t} tangible markings ({ok}), {ctmc.Q.nnz} nonzeros, "
        f"space {t1 - t0:.1f} s wall / {c1 - c0:.1f} s CPU",
        flush=True,
    )
    sol = steady_state(ctmc.Q, tol=tol)
    t2, c2 = time.perf_counter(), _cpu()
    print(
        f"  rtm solver {sol.method}: {t2 - t1:.1f} s wall / {c2 - c1:.1f} s CPU, "
        f"{sol.iterations} iterations, residual {sol.residual:.2e}; "
        f"total {t2 - t0:.1f} s wall / {c2 - c0:.1f} s CPU, peak RSS {_peak_rss_gib():.2f} GiB",
        flush=True,
    )
    if peer:
        t3, c3 = time.perf_counter(), _cpu()
        pi_p, it_p = power_iteration(ctmc.Q, tol=sol.residual)
        t4, c4 = time.perf_counter(), _cpu()
        print(
            f"  peer power iteration: {t4 - t3:.1f} s wall / {c4 - c3:.1f} s CPU, {it_p} "
            f"iterations, residual {residual(ctmc.Q, pi_p):.2e}; ratio power/rtm = "
            f"{(t4 - t3) / (t2 - t1):.1f}x wall, {(c4 - c3) / (c2 - c1):.1f}x CPU; "
            f"max |pi - pi_power| = {np.abs(pi_p - sol.pi).max():.1e}",
            flush=True,
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("n", nargs="*", type=int, default=[3, 4, 5])
    ap.add_argument("--no-peer", action="store_true", help="skip the power-iteration peer")
    ap.add_argument("--tol", type=float, default=1e-10)
    args = ap.parse_args()
    print(check_against_mcc(5))
    for n in args.n:
        run(n, not args.no_peer, args.tol)


if __name__ == "__main__":
    main()

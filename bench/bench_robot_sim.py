"""Benchmark: full Puma 560 dynamics under 1 kHz joint control.

Runs the driver-structured :class:`robot_sim.Simulation` (ring buffer, PD +
gravity controllers, plant with friction, semi-implicit Euler at 1 ms) over a
sequence of quintic moves qz -> qr -> qs -> qn' -> qz for ``--seconds``
simulated seconds and prints the realtime factor (simulated / wall time),
once with the plant's default compiled kernel (:mod:`robot_sim.dynamics_fast`,
numba) and once with the numpy reference kernel (``fast_dynamics=False``).

The peer is a naive implementation of the same physics measured in the same
run: per-link Python objects, the classic link-frame Newton-Euler recursion
with numpy 3-vectors and ``np.cross`` (Luh, Walker and Paul 1980), M(q) from
n unit-acceleration RNE calls, the bias from one more call, gravity
feedforward from another, and ``np.linalg.inv(M + h D) @ rhs`` instead of a
solve. It is checked to follow the same trajectory (max joint difference is
printed), then the ratio of the two speeds is reported.

Run: ``python bench/bench_robot_sim.py [--seconds 10] [--reference-seconds 3]
[--peer-seconds 1]``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from robot_sim import (  # noqa: E402
    JointControllers,
    JointQuintic,
    Plant,
    Simulation,
    default_gains,
    puma560_model,
)

MODEL = puma560_model()
DT = 1e-3
V_S = 0.01  # smoothed-sign velocity, as the plant's default
BATCH = 100  # control periods per timed batch (see run_fast)


def _waypoints() -> list[np.ndarray]:
    p = MODEL.poses
    qn = np.array([0.0, math.pi / 4, -math.pi / 4, 0.5, math.pi / 4, 0.3])  # in-limit "qn"
    return [p["qz"], p["qr"], p["qs"], qn, p["qz"]]


def _segments(seconds: float) -> list[tuple[np.ndarray, np.ndarray, float]]:
    wps = _waypoints()
    out = []
    t = 0.0
    k = 0
    while t < seconds:
        a, b = wps[k % (len(wps) - 1)], wps[k % (len(wps) - 1) + 1]
        out.append((a, b, 2.0))
        t += 2.0
        k += 1
    return out


# --------------------------------------------------------------------------
# Naive peer: the textbook recursion on per-link objects.
class _Link:
    def __init__(self, i: int) -> None:
        self.a = float(MODEL.a_m[i])
        self.d = float(MODEL.d_m[i])
        self.alpha = float(MODEL.alpha_rad[i])
        self.m = float(MODEL.mass_kg[i])
        self.r = np.array(MODEL.r_com_m[i])
        self.I = np.array(MODEL.inertia_com_kgm2[i])
        self.Jm = float(MODEL.Jm_kgm2[i])
        self.G = float(MODEL.G[i])
        self.B = float(MODEL.B_Nms[i])
        self.Tc = (float(MODEL.Tc_pos_Nm[i]), float(MODEL.Tc_neg_Nm[i]))

    def R(self, q: float) -> np.ndarray:
        ct, st = math.cos(q), math.sin(q)
        ca, sa = math.cos(self.alpha), math.sin(self.alpha)
        return np.array([[ct, -st * ca, st * sa], [st, ct * ca, -ct * sa], [0.0, sa, ca]])

    def pstar(self) -> np.ndarray:
        return np.array([self.a, self.d * math.sin(self.alpha), self.d * math.cos(self.alpha)])


LINKS = [_Link(i) for i in range(6)]


def naive_rne(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, grav: float) -> np.ndarray:
    z0 = np.array([0.0, 0.0, 1.0])
    Rs = [lk.R(q[i]) for i, lk in enumerate(LINKS)]
    w = np.zeros(3)
    wd = np.zeros(3)
    vd = np.array([0.0, 0.0, grav])
    F, N = [], []
    for i, lk in enumerate(LINKS):
        Rt = Rs[i].T
        p = lk.pstar()
        wd = Rt @ (wd + z0 * qdd[i] + np.cross(w, z0 * qd[i]))
        w = Rt @ (w + z0 * qd[i])
        vd = np.cross(wd, p) + np.cross(w, np.cross(w, p)) + Rt @ vd
        vc = np.cross(wd, lk.r) + np.cross(w, np.cross(w, lk.r)) + vd
        F.append(lk.m * vc)
        N.append(lk.I @ wd + np.cross(w, lk.I @ w))
    tau = np.zeros(6)
    f = np.zeros(3)
    nn = np.zeros(3)
    for i in reversed(range(6)):
        R = np.eye(3) if i == 5 else Rs[i + 1]
        p = LINKS[i].pstar()
        nn = R @ (nn + np.cross(R.T @ p, f)) + np.cross(p + LINKS[i].r, F[i]) + N[i]
        f = R @ f + F[i]
        tau[i] = nn @ (Rs[i].T @ z0)
    return tau


def naive_friction(qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    f = np.zeros(6)
    slope = np.zeros(6)
    for i, lk in enumerate(LINKS):
        g = abs(lk.G)
        th = math.tanh(qd[i] / V_S)
        tc = lk.Tc[0] if th >= 0 else -lk.Tc[1]
        f[i] = g * lk.B * g * qd[i] + g * tc * th
        slope[i] = g * lk.B * g + g * tc * (1 - th * th) / V_S
    return f, slope


def run_naive(
    segments: list[tuple[np.ndarray, np.ndarray, float]], seconds: float
) -> tuple[float, float, np.ndarray, int]:
    gains = default_gains(MODEL)
    arm = np.array([lk.G**2 * lk.Jm for lk in LINKS])
    q = segments[0][0].copy()
    qd = np.zeros(6)
    steps = round(seconds / DT)
    refs = []
    for a, b, T in segments:
        refs.extend(JointQuintic(a, b, T).samples(DT))
    t0 = time.perf_counter()
    c0 = time.process_time()
    for k in range(steps):
        ref = refs[k]
        g = naive_rne(q, np.zeros(6), np.zeros(6), 9.81)
        u = gains.kp_Nm_rad * (ref.q_rad - q) + gains.kd_Nms_rad * (ref.qd_rad_s - qd) + g
        u = np.clip(u, -MODEL.tau_max_Nm, MODEL.tau_max_Nm)
        M = np.stack([naive_rne(q, np.zeros(6), e, 0.0) for e in np.eye(6)], axis=1) + np.diag(arm)
        bias = naive_rne(q, qd, np.zeros(6), 9.81)
        f, slope = naive_friction(qd)
        qdd = np.linalg.inv(M + np.diag(DT * slope)) @ (u - bias - f)
        qd = qd + DT * qdd
        q = np.clip(q + DT * qd, MODEL.qlim_rad[:, 0], MODEL.qlim_rad[:, 1])
    return time.perf_counter() - t0, time.process_time() - c0, q, steps


def run_fast(
    segments: list[tuple[np.ndarray, np.ndarray, float]],
    seconds: float,
    fast_dynamics: bool = True,
) -> tuple[float, float, np.ndarray, Simulation, float]:
    sim = Simulation(
        MODEL,
        q0_rad=segments[0][0],
        controllers=JointControllers(MODEL, default_gains(MODEL), dt_s=DT),
        plant=Plant(MODEL, segments[0][0], fast_dynamics=fast_dynamics),
    )
    for _, b, T in segments:
        sim.move_joints(b, T)
    steps = round(seconds / DT)
    best = math.inf
    t0 = time.perf_counter()
    c0 = time.process_time()
    # In batches of BATCH periods: the fastest batch (a few ms, shorter than
    # a scheduler time slice) estimates the cost on an unloaded core.
    for start in range(0, steps, BATCH):
        tb = time.perf_counter()
        sim.step(min(BATCH, steps - start))
        best = min(best, (time.perf_counter() - tb) / min(BATCH, steps - start))
    return time.perf_counter() - t0, time.process_time() - c0, sim.q_rad, sim, best


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated seconds (fast)")
    ap.add_argument(
        "--reference-seconds", type=float, default=3.0, help="simulated seconds (numpy kernel)"
    )
    ap.add_argument("--peer-seconds", type=float, default=1.0, help="simulated seconds (naive)")
    args = ap.parse_args(argv)
    segs = _segments(max(args.seconds, args.reference_seconds, args.peer_seconds))

    # Same physics: all start the same motion; compare after peer_seconds.
    # (The first run also loads the compiled kernel, outside every timing.)
    q_fast_short = run_fast(segs, args.peer_seconds)[2]
    q_ref_short = run_fast(segs, args.peer_seconds, fast_dynamics=False)[2]
    wall_naive, cpu_naive, q_naive, _ = run_naive(segs, args.peer_seconds)
    diff_naive = float(np.max(np.abs(q_fast_short - q_naive)))
    diff_ref = float(np.max(np.abs(q_fast_short - q_ref_short)))
    wall_ref, cpu_ref, _, _, best_ref = run_fast(segs, args.reference_seconds, fast_dynamics=False)
    wall_fast, cpu_fast, _, sim, best_fast = run_fast(segs, args.seconds)

    import numba

    print(f"robot_sim full dynamics, 1 kHz control, {args.seconds:g} s simulated")
    print(f"  kernel: {sim.plant.dynamics_kernel} (numba {numba.__version__})")
    print("  (realtime factor = simulated s / wall s; 'cpu' uses process CPU time,")
    print("   which discounts waiting for a core on a shared machine)")
    rows = (
        ("numba kernel", wall_fast, cpu_fast, args.seconds),
        ("numpy kernel", wall_ref, cpu_ref, args.reference_seconds),
        ("naive peer  ", wall_naive, cpu_naive, args.peer_seconds),
    )
    for name, wall, cpu, sim_s in rows:
        steps = round(sim_s / DT)
        print(
            f"  {name}: {sim_s:5.1f} s sim  wall {wall:8.3f} s ({sim_s / wall:7.2f}x, "
            f"{wall / steps * 1e6:8.1f} us/step)  cpu {cpu:8.3f} s ({sim_s / cpu:7.2f}x, "
            f"{cpu / steps * 1e6:8.1f} us/step)"
        )
    for name, best in (("numba kernel", best_fast), ("numpy kernel", best_ref)):
        print(
            f"  {name}: fastest {BATCH}-period batch {best * 1e6:8.1f} us/step "
            f"({DT / best:7.2f}x real time: the unloaded-core estimate)"
        )
    ratio_wall = (args.seconds / wall_fast) / (args.peer_seconds / wall_naive)
    ratio_cpu = (args.seconds / cpu_fast) / (args.peer_seconds / cpu_naive)
    print(f"  ratio numba/naive speed: wall {ratio_wall:6.1f}x  cpu {ratio_cpu:6.1f}x")
    ratio_wall = (args.seconds / wall_fast) / (args.reference_seconds / wall_ref)
    ratio_cpu = (args.seconds / cpu_fast) / (args.reference_seconds / cpu_ref)
    print(f"  ratio numba/numpy speed: wall {ratio_wall:6.1f}x  cpu {ratio_cpu:6.1f}x")
    print(
        f"  same trajectory after {args.peer_seconds:g} s: max |q_numba - q_naive| = "
        f"{diff_naive:.1e} rad, max |q_numba - q_numpy| = {diff_ref:.1e} rad"
    )
    print(f"  faults: {sim.faults.any}, underruns: {sim.counters.underruns}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

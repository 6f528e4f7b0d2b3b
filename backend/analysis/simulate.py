"""Monte Carlo simulation of a GSPN: the independent check of the analytic figures.

Discrete-event simulation of the same :class:`GspnModel` the analysis uses,
but event by event instead of through the state space: in a tangible marking
the enabled timed transitions race (the sojourn is exponential with the total
rate, the winner is drawn with probability rate / total, rates times the
enabling degree under infinite server); in a vanishing marking an immediate
transition of the highest enabled priority fires at once, drawn by weight
(Ajmone Marsan et al. 1995, ch. 2). Randomness comes only from the seeded
numpy Generator passed in.

Confidence intervals (Law 2015, ch. 9): steady-state measures by batch means
over one long run after a warm-up (Student t with B - 1 degrees of freedom);
task measures by independent replications (normal approximation for means
and proportions, with the Wilson interval for proportions near 0 or 1).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.stats import norm
from scipy.stats import t as student_t

from backend.analysis.gspn_model import GspnError, GspnModel

_MAX_IMMEDIATE_RUN = 100_000  # consecutive immediate firings: a timeless trap


@dataclass(frozen=True)
class Estimate:
    """A point estimate with its confidence interval."""

    mean: float
    low: float
    high: float

    def contains(self, value: float) -> bool:
        return self.low <= value <= self.high


class _Stepper:
    """Per-marking firing rule on Python ints (faster than numpy for one marking)."""

    def __init__(self, model: GspnModel) -> None:
        net = model.net
        self.model = model
        arcs = net.arc_pairs
        self.pre, self.inh, self.cap, self.delta = arcs.pre, arcs.inhibit, arcs.cap, arcs.delta
        self.timed = [bool(x) for x in model.timed]
        self.rate = [float(x) for x in model.rate]
        self.infinite = [bool(x) for x in model.infinite]
        self.weight = [float(x) for x in model.weight]
        self.priority = [int(x) for x in model.priority]

    def enabled(self, m: list[int], t: int) -> bool:
        return (
            all(m[p] >= w for p, w in self.pre[t])
            and all(m[p] < w for p, w in self.inh[t])
            and all(m[p] <= lim for p, lim in self.cap[t])
        )

    def fire(self, m: list[int], t: int) -> None:
        for p, d in self.delta[t]:
            m[p] += d

    def choices(self, m: list[int]) -> tuple[bool, list[int], list[float]]:
        """(vanishing?, candidate transitions, their rates or weights)."""
        en = [t for t in range(len(self.timed)) if self.enabled(m, t)]
        imm = [t for t in en if not self.timed[t]]
        if imm:
            top = max(self.priority[t] for t in imm)
            cand = [t for t in imm if self.priority[t] == top]
            return True, cand, [self.weight[t] for t in cand]
        cand, rates = [], []
        for t in en:
            r = self.rate[t]
            if r <= 0:
                continue
            if self.infinite[t]:
                r *= min(m[p] // w for p, w in self.pre[t])
            cand.append(t)
            rates.append(r)
        return False, cand, rates


def _pick(rng: np.random.Generator, weights: list[float]) -> int:
    if len(weights) == 1:
        return 0
    u = rng.random() * sum(weights)
    acc = 0.0
    for i, w in enumerate(weights):
        acc += w
        if u < acc:
            return i
    return len(weights) - 1


@dataclass(frozen=True)
class SteadySimulation:
    mean_tokens: dict[str, Estimate]
    throughput: dict[str, Estimate]
    events: int


def _interval(samples: np.ndarray, confidence: float) -> Estimate:
    b = samples.shape[0]
    mean = float(samples.mean())
    half = float(student_t.ppf(0.5 + confidence / 2, b - 1) * samples.std(ddof=1) / math.sqrt(b))
    return Estimate(mean, mean - half, mean + half)


def simulate_steady(
    model: GspnModel,
    horizon: float,
    rng: np.random.Generator,
    *,
    warmup: float = 0.0,
    batches: int = 20,
    confidence: float = 0.95,
    max_immediate: int = _MAX_IMMEDIATE_RUN,
) -> SteadySimulation:
    """Time averages of tokens and firing rates by batch means.

    Args:
        model: the GSPN.
        horizon: simulated time after the warm-up, split into ``batches`` batches.
        rng: seeded generator.
        warmup: simulated time discarded first.
        max_immediate: consecutive immediate firings taken as a timeless trap.
    """
    if batches < 2 or horizon <= 0:
        raise GspnError("simulation", "needs horizon > 0 and at least 2 batches")
    step = _Stepper(model)
    net = model.net
    m = [int(x) for x in net.m0]
    n_p, n_t = net.n_places, net.n_transitions
    tok = np.zeros((batches, n_p))
    fires = np.zeros((batches, n_t))
    length = horizon / batches
    clock = -warmup
    events = 0
    run = 0
    while clock < horizon:
        vanishing, cand, w = step.choices(m)
        if not cand:
            raise GspnError("simulation", "reached a dead marking: there is no steady state")
        if vanishing:
            run += 1
            if run > max_immediate:
                raise GspnError("simulation", "immediate transitions fire forever (timeless trap)")
            t = cand[_pick(rng, w)]
        else:
            run = 0
            dt = rng.exponential(1.0 / sum(w))
            # Accumulate m over [clock, clock + dt) into the batches it spans.
            a, b_end = clock, min(clock + dt, horizon)
            mv = np.asarray(m, dtype=float)
            while a < b_end:
                if a < 0:
                    a = min(0.0, b_end)
                    continue
                k = min(int(a // length), batches - 1)
                seg_end = min(b_end, (k + 1) * length)
                tok[k] += (seg_end - a) * mv
                a = seg_end
            clock += dt
            if clock >= horizon:
                break
            t = cand[_pick(rng, w)]
        if clock >= 0:
            fires[min(int(clock // length), batches - 1), t] += 1
        step.fire(m, t)
        events += 1
    tok /= length
    fires /= length
    return SteadySimulation(
        mean_tokens={p: _interval(tok[:, i], confidence) for i, p in enumerate(net.place_ids)},
        throughput={
            t: _interval(fires[:, j], confidence) for j, t in enumerate(net.transition_ids)
        },
        events=events,
    )


@dataclass(frozen=True)
class TaskSimulation:
    p_success: Estimate
    p_failure: Estimate
    mean_time: Estimate
    cdf: list[tuple[float, Estimate]]
    runs: int
    censored: int


def _proportion(k: int, n: int, confidence: float) -> Estimate:
    """Wilson score interval (Wilson 1927)."""
    z = float(norm.ppf(0.5 + confidence / 2))
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return Estimate(p, max(0.0, centre - half), min(1.0, centre + half))


def simulate_task(
    model: GspnModel,
    success: Mapping[str, int],
    runs: int,
    rng: np.random.Generator,
    *,
    deadlines: Sequence[float] = (),
    t_max: float = math.inf,
    confidence: float = 0.95,
    max_immediate: int = _MAX_IMMEDIATE_RUN,
) -> TaskSimulation:
    """Independent replications from m0 until success, a dead marking, or ``t_max``.

    Success: the marking covers ``success``. Failure: a dead marking that
    does not. Runs still going at ``t_max`` are censored (counted in neither,
    and excluded from the mean time).
    """
    if runs < 2:
        raise GspnError("simulation", "needs at least 2 runs")
    step = _Stepper(model)
    net = model.net
    goal = [(net.place_index[p], k) for p, k in success.items()]
    times: list[float] = []
    n_ok = n_fail = censored = 0
    for _ in range(runs):
        m = [int(x) for x in net.m0]
        clock = 0.0
        run = 0
        while True:
            if all(m[p] >= k for p, k in goal):
                n_ok += 1
                times.append(clock)
                break
            vanishing, cand, w = step.choices(m)
            if not cand:
                n_fail += 1
                times.append(clock)
                break
            if vanishing:
                run += 1
                if run > max_immediate:
                    raise GspnError(
                        "simulation", "immediate transitions fire forever (timeless trap)"
                    )
            else:
                run = 0
                clock += rng.exponential(1.0 / sum(w))
                if clock > t_max:
                    censored += 1
                    break
            step.fire(m, cand[_pick(rng, w)])
    tarr = np.asarray(times)
    if tarr.size >= 2:
        z = float(norm.ppf(0.5 + confidence / 2))
        half = z * float(tarr.std(ddof=1)) / math.sqrt(tarr.size)
        mean_t = Estimate(float(tarr.mean()), float(tarr.mean()) - half, float(tarr.mean()) + half)
    else:
        mean_t = Estimate(math.nan, -math.inf, math.inf)
    cdf = [(float(d), _proportion(int((tarr <= d).sum()), runs, confidence)) for d in deadlines]
    return TaskSimulation(
        p_success=_proportion(n_ok, runs, confidence),
        p_failure=_proportion(n_fail, runs, confidence),
        mean_time=mean_t,
        cdf=cdf,
        runs=runs,
        censored=censored,
    )


def simulate_transient(
    model: GspnModel,
    times: Sequence[float],
    runs: int,
    rng: np.random.Generator,
    *,
    confidence: float = 0.95,
    max_immediate: int = _MAX_IMMEDIATE_RUN,
) -> list[dict[str, Estimate]]:
    """E[m(p) at time t] for each t by independent replications from m0.

    A run that reaches a dead marking stays there. Vanishing markings take
    no time, so the marking at t is the tangible one current at t.
    """
    if runs < 2:
        raise GspnError("simulation", "needs at least 2 runs")
    if any(t < 0 for t in times):
        raise GspnError("simulation", "a time is negative")
    step = _Stepper(model)
    net = model.net
    order = sorted(range(len(times)), key=lambda i: times[i])
    samples = np.zeros((len(times), runs, net.n_places))
    for r in range(runs):
        m = [int(x) for x in net.m0]
        clock = 0.0
        k = 0
        run = 0
        while k < len(order):
            vanishing, cand, w = step.choices(m)
            if vanishing:
                run += 1
                if run > max_immediate:
                    raise GspnError(
                        "simulation", "immediate transitions fire forever (timeless trap)"
                    )
                step.fire(m, cand[_pick(rng, w)])
                continue
            run = 0
            nxt = clock + rng.exponential(1.0 / sum(w)) if cand else math.inf
            while k < len(order) and times[order[k]] < nxt:
                samples[order[k], r] = m
                k += 1
            if cand:
                clock = nxt
                step.fire(m, cand[_pick(rng, w)])
    z = float(norm.ppf(0.5 + confidence / 2))
    out = []
    for i in range(len(times)):
        mean = samples[i].mean(axis=0)
        half = z * samples[i].std(axis=0, ddof=1) / math.sqrt(runs)
        out.append(
            {
                p: Estimate(float(mean[j]), float(mean[j] - half[j]), float(mean[j] + half[j]))
                for j, p in enumerate(net.place_ids)
            }
        )
    return out

"""The GSPN of a net document: every transition resolved to timed or immediate.

Two timing views live in a document (backend.petri.timing):

* **Transition-timed GSPN** (Ajmone Marsan et al. 1995, ch. 2): a timed
  transition fires after an exponential delay of rate ``rate_per_s``; with
  *infinite server* semantics the rate is multiplied by the enabling degree
  (min over input places of floor(m(p) / w(p, t))). Immediate transitions fire
  in zero time; among the enabled immediate transitions of the highest
  priority one is chosen with probability proportional to its weight.
* **P-timed model of the paper (section II.C)**: a primitive-task place p has
  an exponential sojourn of rate mu (``timing.places[p]``, else 1 / the mean
  duration of the selected primitive action), then a *random switch* picks the
  success exit with probability R (the primitive task's reliability) and a
  failure/error exit with probability 1 - R.

The mapping used here (documented in docs/gspn.md): every output transition t
of a P-timed place p becomes a timed transition of rate ``mu * q_t`` with
``q_t = R * w_t / sum_{success} w`` on success exits and
``q_t = (1 - R) * w_t / sum_{failure+error} w`` on failure and error exits
(``w_t`` the transition's weight if it has an immediate timing entry, else 1).
A race of exponentials of rates mu*q_t is the same process as one exp(mu)
sojourn followed by a switch with probabilities q_t (the minimum of
independent exponentials is exponential with the summed rate and the winner is
independent of the time, Ross 2014, section 5.2.3), so the mapping is exact
whenever the exits of p are enabled together while p is marked (the usual
free-choice primitive-task pattern). The mapped transitions use infinite-server
semantics, so each token in p has its own sojourn.

Transitions without a timing entry: when the net has P-timed places they are
immediate with weight 1 and priority 1 (the control logic of a robotic task is
timeless next to its primitive tasks); otherwise this is an error naming the
transition ("has no rate").
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from backend.analysis.cost import (
    ActionFigures,
    all_action_figures,
    default_rho,
    task_action_figures,
    task_figures,
)
from backend.petri.compiled import CompiledNet
from backend.petri.document import NetDocument
from backend.petri.errors import NetError
from backend.petri.interpretation import PrimitiveTask
from backend.petri.timing import ServerSemantics, TransitionKind


class GspnError(NetError):
    """Bad GSPN input or a model the analysis refuses (CLI exit code 2)."""


@dataclass(frozen=True, eq=False)
class GspnModel:
    """A compiled net with one timing per transition (index order of ``net``).

    Attributes:
        net: the compiled structure.
        timed: bool (T,), True for timed transitions.
        rate: float (T,), exponential rate of timed transitions (0 for immediate).
        infinite: bool (T,), infinite-server semantics (timed only).
        weight: float (T,), random-switch weight of immediate transitions (0 for timed).
        priority: int (T,), priority of immediate transitions (0 for timed).
    """

    net: CompiledNet
    timed: np.ndarray
    rate: np.ndarray
    infinite: np.ndarray
    weight: np.ndarray
    priority: np.ndarray

    def enabled(self, m: np.ndarray) -> np.ndarray:
        """Enabled mask (k, T) of a batch of markings (k, P): structure only.

        The compiled net's sparse firing rule, in blocks of rows, so the
        temporaries stay O(block * arcs).
        """
        m = np.atleast_2d(m)
        out = np.empty((m.shape[0], self.net.n_transitions), dtype=bool)
        for a in range(0, m.shape[0], 1 << 14):  # bounds the (rows x arcs) temporaries
            out[a : a + (1 << 14)] = self.net.enabled_mask(m[a : a + (1 << 14)])
        return out

    def degree(self, m: np.ndarray, t: int) -> np.ndarray:
        """Enabling degree of transition t in markings m (k, P) (infinite server)."""
        return self.net.enabling_degree(m, t)

    def timed_rates(self, m: np.ndarray, t: int) -> np.ndarray:
        """Firing rate of timed transition t in markings m (k, P), where enabled."""
        if self.infinite[t]:
            return self.rate[t] * self.degree(m, t)
        return np.full(m.shape[0], self.rate[t])


def action_reliability(
    task: PrimitiveTask,
    policy: Mapping[str, float] | None = None,
    rho: float | None = None,
    figures: tuple[ActionFigures, ...] | None = None,
) -> tuple[float, float | None]:
    """Reliability and mean duration of a primitive task under a selection policy.

    The actions' R and C come from backend.analysis.cost (eqs. (1)-(4), trial
    tables included). Without a policy the action minimising J = 1 - R + rho C
    (eq. (5); rho = 1 / max C over the given actions unless passed, the whole
    net's actions in :func:`build_model`) is selected; with a policy (action
    name -> probability) the reliability is the mixture sum_a p_a R_a and the
    mean duration the mixture of means.

    Returns:
        (R, mean duration in s, or None when the selected actions give none).
    """
    figs = figures if figures is not None else task_action_figures(task)
    if rho is None:
        rho = default_rho(figs)
    actions = {a.name: a for a in task.actions}
    if not policy:
        fig, chosen = task_figures(figs, rho, "best")
        return fig.reliability, actions[str(chosen)].mean_duration_s
    fig, _ = task_figures(figs, rho, "learned", policy)
    durations = [(p, actions[name].mean_duration_s) for name, p in policy.items() if p > 0]
    if any(d is None for _, d in durations):
        return fig.reliability, None
    return fig.reliability, sum(p * float(d) for p, d in durations if d is not None)


def build_model(
    doc: NetDocument,
    *,
    reliability: Mapping[str, float] | None = None,
    policy: Mapping[str, Mapping[str, float]] | None = None,
) -> GspnModel:
    """Resolve the timing of every transition of ``doc`` (see the module docstring).

    Args:
        doc: the net document.
        reliability: optional override place -> R of P-timed places.
        policy: optional place -> {action name: probability} selection policy.

    Raises:
        GspnError: naming the transition or place whose timing is missing or
            contradictory.
    """
    net = CompiledNet.from_net(doc.net)
    n_t = net.n_transitions
    timed = np.zeros(n_t, dtype=bool)
    rate = np.zeros(n_t)
    infinite = np.zeros(n_t, dtype=bool)
    weight = np.zeros(n_t)
    priority = np.zeros(n_t, dtype=np.int64)
    timing = doc.timing.transitions
    interp = doc.interpretation

    # P-timed places: explicit place timing, or a primitive task whose action has a duration.
    ptimed: dict[str, tuple[float, float]] = {}
    figures = all_action_figures(doc)
    rho = default_rho(f for figs in figures.values() for f in figs)  # A: all actions (eq. 5)
    for task in interp.primitive_tasks:
        rel, mean = action_reliability(
            task, (policy or {}).get(task.place), rho, figures[task.place]
        )
        place_timing = doc.timing.places.get(task.place)
        if place_timing is not None:
            ptimed[task.place] = (place_timing.rate_per_s, rel)
        elif mean is not None:
            ptimed[task.place] = (1.0 / mean, rel)
    for p, pt in doc.timing.places.items():
        if p not in ptimed:
            ptimed[p] = (pt.rate_per_s, 1.0)
    for task in interp.primitive_tasks:
        exits = [net.transition_ids[j] for j in net.consumers.row(net.place_index[task.place])[0]]
        untimed = [t for t in exits if t not in timing]
        if task.place not in ptimed and untimed:
            # Silently making its exits immediate would ignore R and the duration.
            raise GspnError(
                f"primitive task {task.place}",
                "has no duration: give timing.places or a mean_duration_s for its actions "
                f"(or timing for {', '.join(untimed)})",
            )
    for p, r in (reliability or {}).items():
        if p not in ptimed:
            raise GspnError(f"place {p}", "reliability given for a place that is not P-timed")
        if not 0.0 <= r <= 1.0:
            raise GspnError(f"place {p}", f"reliability {r} is not in [0, 1]")
        ptimed[p] = (ptimed[p][0], r)

    mapped: dict[str, str] = {}
    for p, (mu, rel) in ptimed.items():
        i = net.place_index[p]
        outs = [net.transition_ids[j] for j in net.consumers.row(i)[0]]
        if not outs:
            raise GspnError(f"place {p}", "is P-timed but has no output transition")
        task = interp.task_for_place(p)
        success = set(task.success_transitions) if task else set()
        failing = set(task.failure_transitions + task.error_transitions) if task else set()
        if not success and not failing:
            success = set(outs)  # a plain timed place: the switch is by weight alone
        other = [t for t in outs if t not in success and t not in failing]
        if other:
            raise GspnError(
                f"place {p}",
                f"output transition(s) {', '.join(other)} are neither success nor failure exits",
            )
        if rel < 1.0 and not failing:
            raise GspnError(
                f"place {p}", f"reliability {rel} < 1 but the place has no failure/error exit"
            )
        for t in outs:
            if t in mapped:
                raise GspnError(
                    f"transition {t}", f"is an exit of two P-timed places ({mapped[t]} and {p})"
                )
            mapped[t] = p
            tt = timing.get(t)
            if tt is not None and tt.kind is TransitionKind.TIMED:
                raise GspnError(
                    f"transition {t}",
                    f"has its own rate but is an exit of P-timed place {p}; give one or the other",
                )
        for group, share in ((success, rel), (failing, 1.0 - rel)):
            ws = {t: (timing[t].weight or 1.0) if t in timing else 1.0 for t in group}
            total = sum(ws.values())
            for t, w in ws.items():
                j = net.transition_index[t]
                timed[j] = True
                infinite[j] = True
                rate[j] = mu * share * w / total
    for j, t in enumerate(net.transition_ids):
        if t in mapped:
            continue
        tt = timing.get(t)
        if tt is None:
            if not ptimed:
                raise GspnError(f"transition {t}", "has no rate (no timing entry)")
            weight[j], priority[j] = 1.0, 1
        elif tt.kind is TransitionKind.TIMED:
            if tt.rate_per_s is None:
                raise GspnError(f"transition {t}", "is timed but has no rate")
            timed[j] = True
            rate[j] = tt.rate_per_s
            infinite[j] = tt.server is ServerSemantics.INFINITE
            if infinite[j] and not net.pre_csr.row(j)[0].size:
                raise GspnError(f"transition {t}", "infinite-server transition without input place")
        else:
            weight[j] = tt.weight if tt.weight is not None else 1.0
            priority[j] = tt.priority
    # Exits whose share is zero (R = 1 or R = 0) never fire: rate 0 means "disabled".
    for arr in (timed, rate, infinite, weight, priority):
        arr.setflags(write=False)
    return GspnModel(net, timed, rate, infinite, weight, priority)

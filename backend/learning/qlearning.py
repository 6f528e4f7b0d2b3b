"""Q-learning at the decision points of a net (beyond the paper: its future work).

The paper learns which primitive action translates a primitive task
(eqs. (8)-(10)). Where the net itself leaves a choice free -- a conflict
whose transitions carry no event condition and are not the success, failure
or error exits of a primitive task -- the controller may choose, and which
branch is better is learned here from the task's outcome (Watkins and Dayan
1992; Sutton and Barto 2018, sec. 6.5):

    Q(s, a) <- Q(s, a) + alpha [r + gamma max_a' Q(s', a') - Q(s, a)]

where s is a decision state (the decision place and the marking), a a
transition of the conflict, s' the next decision state met (the steps in
between are the environment), and the reward r is delayed: 1 when the run
reaches the goal with every primitive task successful, 0 when a primitive
task is unsuccessful (the run ends there: the state does not remember the
failure, so later decisions must not be blamed for it), when a dead marking
other than the goal is reached, or when ``max_steps`` runs out. With
gamma = 1 and 0/1 rewards Q(s, a) estimates the probability that the task
succeeds after choosing a in s.

The simulation draws each primitive task's outcome from its reliability and
chooses uniformly among the other enabled transitions (events are the
environment's). Selection is epsilon-greedy with an injected generator.
This module needs only numpy: the net is anything with ``place_ids``,
``transition_ids``, ``pre``, ``post`` and ``m0`` arrays and an
``enabled_mask(m)`` method, e.g. :class:`backend.petri.compiled.CompiledNet`.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping
from dataclasses import dataclass
from typing import Any, Protocol, TypedDict

import numpy as np

from backend.learning.automaton import LearningError

Q_FORMAT = "rtm-q-values"


class NetStructure(Protocol):
    place_ids: tuple[str, ...]
    transition_ids: tuple[str, ...]
    pre: np.ndarray
    post: np.ndarray
    m0: np.ndarray

    def enabled_mask(self, m: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class DecisionPoint:
    """A free-choice conflict: ``place`` and its output transitions."""

    place: str
    transitions: tuple[str, ...]


@dataclass(frozen=True)
class TaskOutcome:
    """How a primitive-task place ends in the simulation."""

    reliability: float
    success: tuple[str, ...]
    failure: tuple[str, ...] = ()
    error: tuple[str, ...] = ()


def decision_points(net: NetStructure, event_driven: Collection[str]) -> tuple[DecisionPoint, ...]:
    """Places with two or more output transitions, none of them event-driven.

    Args:
        net: the net structure.
        event_driven: transitions whose firing is decided by events: those
            with a condition and the exits of primitive tasks.
    """
    driven = set(event_driven)
    points = []
    for i, place in enumerate(net.place_ids):
        outs = tuple(net.transition_ids[j] for j in np.flatnonzero(net.pre[i] > 0))
        if len(outs) >= 2 and not driven.intersection(outs):
            points.append(DecisionPoint(place, outs))
    return tuple(points)


def _marking_label(place_ids: tuple[str, ...], m: tuple[int, ...]) -> str:
    return ", ".join(f"{p}:{n}" for p, n in zip(place_ids, m, strict=True) if n) or "(empty)"


class QEntry(TypedDict):
    """One learned value Q(place, marking, transition) and its visit count."""

    place: str
    marking: list[int]
    transition: str
    q: float
    visits: int


class QDoc(TypedDict):
    """Q-values as one JSON document (:meth:`QLearner.to_dict`)."""

    format: str
    places: list[str]
    alpha: float | None
    gamma: float
    epsilon: float
    initial: float
    entries: list[QEntry]


class QLearner:
    """Tabular Q over (decision place, marking) x transition.

    Args:
        place_ids: the net's places (markings are keyed in this order).
        alpha: learning rate in (0, 1], or None for 1 / visits(s, a)
            (the sample average).
        gamma: discount in [0, 1].
        epsilon: exploration probability of the epsilon-greedy choice.
        initial: Q of a pair never updated.
    """

    def __init__(
        self,
        place_ids: tuple[str, ...],
        alpha: float | None = 0.1,
        gamma: float = 1.0,
        epsilon: float = 0.1,
        initial: float = 0.0,
    ) -> None:
        if alpha is not None and not (0.0 < alpha <= 1.0):
            raise LearningError("q-learning", f"alpha must be in (0, 1], got {alpha!r}")
        if not 0.0 <= gamma <= 1.0:
            raise LearningError("q-learning", f"gamma must be in [0, 1], got {gamma!r}")
        if not 0.0 <= epsilon <= 1.0:
            raise LearningError("q-learning", f"epsilon must be in [0, 1], got {epsilon!r}")
        if not math.isfinite(initial):
            raise LearningError("q-learning", f"initial value must be finite, got {initial!r}")
        self.place_ids = tuple(place_ids)
        self.alpha = alpha
        self.gamma = gamma
        self.epsilon = epsilon
        self.initial = initial
        self._q: dict[tuple[str, tuple[int, ...], str], float] = {}
        self._visits: dict[tuple[str, tuple[int, ...], str], int] = {}

    def value(self, place: str, marking: tuple[int, ...], transition: str) -> float:
        return self._q.get((place, marking, transition), self.initial)

    def greedy(self, place: str, marking: tuple[int, ...], options: tuple[str, ...]) -> str:
        """The option of highest Q (the first listed on ties)."""
        return max(options, key=lambda t: (self.value(place, marking, t), -options.index(t)))

    def choose(
        self,
        place: str,
        marking: tuple[int, ...],
        options: tuple[str, ...],
        rng: np.random.Generator,
    ) -> str:
        if float(rng.random()) < self.epsilon:
            return options[int(rng.integers(len(options)))]
        return self.greedy(place, marking, options)

    def update(
        self,
        state: tuple[str, tuple[int, ...]],
        transition: str,
        reward: float,
        next_state: tuple[str, tuple[int, ...], tuple[str, ...]] | None,
    ) -> None:
        """One Q-learning step; ``next_state`` None means the run ended."""
        place, marking = state
        key = (place, marking, transition)
        target = reward
        if next_state is not None:
            np_, nm, options = next_state
            target += self.gamma * max(self.value(np_, nm, t) for t in options)
        n = self._visits.get(key, 0) + 1
        self._visits[key] = n
        rate = 1.0 / n if self.alpha is None else self.alpha
        old = self._q.get(key, self.initial)
        self._q[key] = old + rate * (target - old)

    def values(self) -> dict[str, dict[str, float]]:
        """Learned Q for a GUI: ``"place @ marking" -> {transition: Q}``."""
        out: dict[str, dict[str, float]] = {}
        for (place, marking, t), q in sorted(self._q.items()):
            out.setdefault(f"{place} @ {_marking_label(self.place_ids, marking)}", {})[t] = q
        return out

    def to_dict(self) -> QDoc:
        return {
            "format": Q_FORMAT,
            "places": list(self.place_ids),
            "alpha": self.alpha,
            "gamma": self.gamma,
            "epsilon": self.epsilon,
            "initial": self.initial,
            "entries": [
                {
                    "place": place,
                    "marking": list(marking),
                    "transition": t,
                    "q": q,
                    "visits": self._visits.get((place, marking, t), 0),
                }
                for (place, marking, t), q in sorted(self._q.items())
            ],
        }

    @classmethod
    def from_dict(cls, data: Any) -> QLearner:
        if not isinstance(data, Mapping) or data.get("format") != Q_FORMAT:
            raise LearningError("q-values", f"not an {Q_FORMAT!r} document")
        try:
            learner = cls(
                tuple(data["places"]),
                data["alpha"],
                data["gamma"],
                data["epsilon"],
                data["initial"],
            )
            for e in data["entries"]:
                marking = tuple(int(n) for n in e["marking"])
                if len(marking) != len(learner.place_ids):
                    raise LearningError("q-values", f"marking of {e['place']} has the wrong length")
                key = (str(e["place"]), marking, str(e["transition"]))
                learner._q[key] = float(e["q"])
                learner._visits[key] = int(e["visits"])
        except (KeyError, TypeError) as err:
            raise LearningError("q-values", f"malformed entry ({err})") from None
        return learner

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, QLearner):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True)
class Episode:
    success: bool
    steps: int
    fired: tuple[str, ...]
    reason: str


def run_episode(
    net: NetStructure,
    learner: QLearner,
    points: tuple[DecisionPoint, ...],
    outcomes: Mapping[str, TaskOutcome],
    rng: np.random.Generator,
    goal: Mapping[str, int] | None = None,
    max_steps: int = 1000,
    learn: bool = True,
) -> Episode:
    """Play one run of the net, learning at its decision points.

    Args:
        net: the net structure.
        learner: the Q table (updated in place when ``learn``).
        points: the decision points (see :func:`decision_points`).
        outcomes: primitive-task place -> its reliability and exits.
        rng: the injected generator.
        goal: places and token counts that mark success (default: any dead
            marking is the goal).
        max_steps: bound on the firings of one run.
        learn: False plays greedily without updating (epsilon ignored).
    """
    p_index = {p: i for i, p in enumerate(net.place_ids)}
    t_index = {t: j for j, t in enumerate(net.transition_ids)}
    incidence = net.post - net.pre
    goal_idx = [(p_index[p], n) for p, n in (goal or {}).items()]
    point_idx = [(p_index[d.place], d) for d in points]
    outcome_idx = [(p_index[p], o) for p, o in outcomes.items()]
    m = np.array(net.m0, dtype=np.int64)
    pending: tuple[tuple[str, tuple[int, ...]], str] | None = None
    fired: list[str] = []

    def finish(success: bool, reason: str) -> Episode:
        if learn and pending is not None:
            learner.update(pending[0], pending[1], 1.0 if success else 0.0, None)
        return Episode(success, len(fired), tuple(fired), reason)

    for _ in range(max_steps):
        if goal_idx and all(m[i] >= n for i, n in goal_idx):
            return finish(True, "goal reached")
        enabled = {net.transition_ids[j] for j in np.flatnonzero(net.enabled_mask(m))}
        if not enabled:
            if goal_idx:
                return finish(False, "dead marking that is not the goal")
            return finish(True, "dead marking reached")
        choice: str | None = None
        for i, d in point_idx:
            options = tuple(t for t in d.transitions if t in enabled)
            if m[i] > 0 and options:
                key = tuple(int(x) for x in m)
                if len(options) == 1:
                    choice = options[0]
                    break
                if learn:
                    if pending is not None:
                        learner.update(pending[0], pending[1], 0.0, (d.place, key, options))
                    choice = learner.choose(d.place, key, options, rng)
                    pending = ((d.place, key), choice)
                else:
                    choice = learner.greedy(d.place, key, options)
                break
        exits: set[str] = set()
        if choice is None:
            for i, o in outcome_idx:
                if m[i] <= 0:
                    continue
                bad = [t for t in (*o.failure, *o.error) if t in enabled]
                exits.update(bad)
                good = [t for t in o.success if t in enabled]
                if not good or choice is not None:
                    continue  # the outcome is drawn when the task can complete
                if float(rng.random()) < o.reliability:
                    choice = good[int(rng.integers(len(good)))]
                else:
                    if bad:
                        fired.append(bad[int(rng.integers(len(bad)))])
                    return finish(False, f"primitive task at {net.place_ids[i]} unsuccessful")
        if choice is None:
            # Exits of primitive tasks fire only through an outcome draw.
            ordered = sorted(enabled - exits, key=t_index.__getitem__)
            if not ordered:
                return finish(
                    False, "only primitive-task exits are enabled and no task can succeed"
                )
            choice = ordered[int(rng.integers(len(ordered)))]
        m = m + incidence[:, t_index[choice]]
        fired.append(choice)
    return finish(False, f"no end within {max_steps} steps")


def train(
    net: NetStructure,
    learner: QLearner,
    points: tuple[DecisionPoint, ...],
    outcomes: Mapping[str, TaskOutcome],
    episodes: int,
    rng: np.random.Generator,
    goal: Mapping[str, int] | None = None,
    max_steps: int = 1000,
) -> list[Episode]:
    """Run ``episodes`` learning runs; returns their results in order."""
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 0:
        raise LearningError(
            "q-learning", f"episodes must be a non-negative integer, got {episodes!r}"
        )
    return [
        run_episode(net, learner, points, outcomes, rng, goal, max_steps) for _ in range(episodes)
    ]

"""Learning the optimal translation of a primitive task (paper III.C, eqs. 8-10).

Each primitive task has alternative primitive actions. :class:`ActionLearner`
keeps, per action i, the reliability estimate R_hat_i, the number of trials
n_i and the selection probability p_i, and updates them with Fu's
reinforcement scheme (Fu 1970; Lima and Saridis 1996):

* eq. (8), after action i ran with outcome y in {0, 1}:
  R_hat_i(n_i + 1) = R_hat_i(n_i) + (y - R_hat_i(n_i)) / (n_i + 1),
  i.e. R_hat_i is the sample mean of the outcomes of i;
* eq. (10): lambda_i(n) = 1 where J_hat_i(n) = 1 - R_hat_i(n) + rho * C_i
  (eq. (5) with the current estimate) is minimal, else 0. When several
  actions tie, the unit mass is split equally among them, so that lambda
  (and therefore p) stays a probability distribution;
* eq. (9), the standard Fu/Mendel form
  p_i(n + 1) = p_i(n) + (lambda_i(n) - p_i(n)) / (n + 1), with n = sum_i n_i.
  The paper prints p_i(n + 1) inside the bracket, an apparent typo (the
  equation would then be implicit); we implement the standard form. With
  n counted from 0, p(n) is exactly the running mean of lambda(0..n-1).

Statuses (paper III.C): ``success`` gives y = 1, ``failure`` y = 0. An
``error`` (specifications not met, error recovery required) also counts as
y = 0 in eq. (8) -- the action did not meet the specifications -- and is
additionally tallied in ``errors`` so that the executor and the GUI can show
it apart.

Initial estimates default to 1.0 (optimism): every untried action then has
J_hat_i = rho * C_i, a lower bound of its true J_i, so an action is never
starved before its first trial; eq. (8) replaces the initial value by the
first outcome (its gain is 1 when n_i = 0).

Exploration (beyond the paper, needed for its convergence claim): with 0/1
lambda and gain 1/(n + 1), p_i(n) is the fraction of past steps in which i
was the minimiser, so an action whose first trials failed can keep p_i = 0
and never run again -- the scheme then locks onto a suboptimal action (a
test shows such a seed). Convergence with probability one needs every
action to be tried infinitely often, so :meth:`ActionLearner.choose` samples
from q_i = (1 - eps_n) p_i + eps_n / k with eps_n = min(1, c / sqrt(n + 1))
(c = ``exploration``; sum eps_n diverges, eps_n -> 0, the usual GLIE
condition, Singh et al. 2000). Eqs. (8)-(10) are unchanged and p is what is
reported; ``exploration=0`` gives the paper's scheme exactly.

The state round-trips exactly through :meth:`ActionLearner.to_dict` /
:meth:`ActionLearner.from_dict` (JSON floats are written with ``repr``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, TypedDict

import numpy as np

STATE_FORMAT = "rtm-learning-state"
STATE_VERSION = 1


class ActionRow(TypedDict):
    """One alternative of a task's saved state: C_i, R_hat_i (eq. 8), n_i,
    the errors among them and p_i (eq. 9)."""

    name: str
    cost: float
    estimate: float
    trials: int
    errors: int
    probability: float


class TaskState(TypedDict):
    """A learner as JSON (:meth:`ActionLearner.to_dict`): rho, the
    exploration constant c, n = sum_i n_i and one row per action."""

    task: str
    rho: float
    exploration: float
    steps: int
    actions: list[ActionRow]


class LearningStateDoc(TypedDict):
    """The learners of a net as one JSON document (:meth:`LearningState.to_dict`)."""

    format: str
    version: int
    tasks: dict[str, TaskState]


# Probabilities are checked against sum 1 within this tolerance on load.
_SUM_TOLERANCE = 1e-9


class LearningError(ValueError):
    """Bad learning input or state: names the element and the problem."""

    def __init__(self, element: str | None, problem: str) -> None:
        self.element = element
        self.problem = problem
        super().__init__(f"{element}: {problem}" if element else problem)


class Status(StrEnum):
    """Primitive action statuses of paper III.C."""

    SUCCESS = "success"
    FAILURE = "failure"
    ERROR = "error"


def _finite(value: Any, element: str, what: str, low: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise LearningError(element, f"{what} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise LearningError(element, f"{what} must be finite, got {value!r}")
    if low is not None and v < low:
        raise LearningError(element, f"{what} must be >= {low}, got {value!r}")
    return v


@dataclass(frozen=True)
class Draw:
    """One selection of :meth:`ActionLearner.draw`: the action and why.

    Attributes:
        action: the action drawn.
        explored: drawn by the exploration share eps_n (uniformly), not from p.
        epsilon: eps_n at the draw.
        probabilities: p_i at the draw (eq. 9, what the learner reports).
        sampled: q_i = (1 - eps_n) p_i + eps_n / k, the distribution sampled.
        target: lambda_i at the draw (eq. 10 from the current estimates):
            the point p moves towards, not the action that runs.
    """

    action: str
    explored: bool
    epsilon: float
    probabilities: tuple[float, ...]
    sampled: tuple[float, ...]
    target: tuple[float, ...]


class ActionLearner:
    """Estimates and selection probabilities of the actions of one primitive task.

    Args:
        task: the primitive task (its place id), used in error messages.
        actions: the names of its alternative primitive actions.
        costs: C_i of each action (eqs. (1)-(4), computed a priori).
        rho: the weight of eq. (5).
        initial_estimates: R_hat_i before any trial (default 1.0 each).
        exploration: c of the decaying exploration eps_n = c / sqrt(n + 1)
            (0 = the paper's scheme exactly).

    >>> a = ActionLearner("locate", ["fast", "slow"], [1.0, 4.0], rho=0.25, exploration=0.0)
    >>> a.probabilities
    (0.5, 0.5)
    >>> a.update("fast", "success"); a.probabilities
    (1.0, 0.0)
    >>> for _ in range(3): a.update("fast", "failure")
    >>> a.estimates, a.cost_estimates()  # J_hat of both actions now tie at 1.0
    ((0.25, 1.0), (1.0, 1.0))
    >>> a.probabilities  # p(4) = p(3) + (lambda(3) - p(3)) / 4, lambda = (1/2, 1/2)
    (0.875, 0.125)
    """

    def __init__(
        self,
        task: str,
        actions: Sequence[str],
        costs: Sequence[float],
        rho: float,
        initial_estimates: Sequence[float] | None = None,
        exploration: float = 1.0,
    ) -> None:
        self.task = task
        where = f"primitive task {task}"
        names = tuple(actions)
        if not names:
            raise LearningError(where, "needs at least one primitive action")
        for name in names:
            if not isinstance(name, str) or not name:
                raise LearningError(where, f"action names must be non-empty strings, got {name!r}")
        if len(set(names)) != len(names):
            raise LearningError(where, "two primitive actions have the same name")
        if len(costs) != len(names):
            raise LearningError(where, f"{len(costs)} costs for {len(names)} actions")
        self.actions = names
        self.costs = tuple(
            _finite(c, f"{where} action {n}", "cost", 0.0)
            for n, c in zip(names, costs, strict=True)
        )
        self.rho = _finite(rho, where, "rho", 0.0)
        self.exploration = _finite(exploration, where, "exploration", 0.0)
        k = len(names)
        if initial_estimates is None:
            est = [1.0] * k
        else:
            if len(initial_estimates) != k:
                raise LearningError(
                    where, f"{len(initial_estimates)} initial estimates for {k} actions"
                )
            est = [_finite(r, where, "initial estimate", 0.0) for r in initial_estimates]
            if any(r > 1.0 for r in est):
                raise LearningError(where, "initial estimates must lie in [0, 1]")
        self._estimates = est
        self._trials = [0] * k
        self._errors = [0] * k
        self._probabilities = [1.0 / k] * k
        self._steps = 0

    # -- read-only views -------------------------------------------------
    @property
    def estimates(self) -> tuple[float, ...]:
        """R_hat_i, eq. (8)."""
        return tuple(self._estimates)

    @property
    def trials(self) -> tuple[int, ...]:
        """n_i, the number of times each action ran."""
        return tuple(self._trials)

    @property
    def errors(self) -> tuple[int, ...]:
        """How many of the n_i runs ended with status ``error``."""
        return tuple(self._errors)

    @property
    def probabilities(self) -> tuple[float, ...]:
        """p_i, eq. (9)."""
        return tuple(self._probabilities)

    @property
    def steps(self) -> int:
        """n = sum_i n_i."""
        return self._steps

    def cost_estimates(self) -> tuple[float, ...]:
        """J_hat_i = 1 - R_hat_i + rho * C_i: eq. (5) with the estimate of eq. (8)."""
        return tuple(
            1.0 - r + self.rho * c for r, c in zip(self._estimates, self.costs, strict=True)
        )

    def reinforcement(self) -> tuple[float, ...]:
        """lambda_i of eq. (10), the unit mass split equally among ties."""
        j = self.cost_estimates()
        best = min(j)
        # Exact float equality is what eq. (10) says; the estimates are sample
        # means of 0/1 outcomes, so genuine ties compare equal exactly.
        winners = [i for i, v in enumerate(j) if v == best]
        share = 1.0 / len(winners)
        lam = [0.0] * len(j)
        for i in winners:
            lam[i] = share
        return tuple(lam)

    def index(self, action: str | int) -> int:
        if isinstance(action, int) and not isinstance(action, bool):
            if not 0 <= action < len(self.actions):
                raise LearningError(f"primitive task {self.task}", f"no action number {action}")
            return action
        try:
            return self.actions.index(action)  # type: ignore[arg-type]
        except ValueError:
            raise LearningError(
                f"primitive task {self.task}",
                f"no primitive action {action!r} (known: {', '.join(self.actions)})",
            ) from None

    def best_action(self) -> str:
        """The action of highest probability (first one on ties)."""
        p = self._probabilities
        return self.actions[max(range(len(p)), key=lambda i: (p[i], -i))]

    # -- the scheme --------------------------------------------------------
    def exploration_rate(self) -> float:
        """eps_n = min(1, c / sqrt(n + 1))."""
        return min(1.0, self.exploration / math.sqrt(self._steps + 1))

    def selection_probabilities(self) -> tuple[float, ...]:
        """q_i = (1 - eps_n) p_i + eps_n / k, the distribution :meth:`choose` samples."""
        eps = self.exploration_rate()
        k = len(self.actions)
        return tuple((1.0 - eps) * p + eps / k for p in self._probabilities)

    def choose(self, rng: np.random.Generator) -> str:
        """Sample an action from q (= p when exploration is 0) with the injected generator."""
        return self.draw(rng).action

    def draw(self, rng: np.random.Generator) -> Draw:
        """Sample an action from q and say how it was drawn.

        One uniform u walks the partial sums of q_i = (1 - eps_n) p_i + eps_n / k
        (the same action as before for the same u). Each segment q_i is split
        into its share from p, (1 - eps_n) p_i, followed by its share from the
        exploration, eps_n / k: u in the latter is an *exploration* draw.
        The explore shares add up to eps_n and are equal, so this is the
        two-stage sampler "with probability eps_n uniformly, else from p"
        made from a single u: ``explored`` is true with probability eps_n,
        and given it the action is uniform (given not, it is drawn from p).
        """
        eps = self.exploration_rate()
        k = len(self.actions)
        p = tuple(self._probabilities)
        q = tuple((1.0 - eps) * pi + eps / k for pi in p)
        u = float(rng.random())
        acc = 0.0
        last = 0
        chosen = None
        for i, qi in enumerate(q):
            if qi <= 0.0:
                continue
            last = i
            if u < acc + qi:
                chosen = i
                break
            acc += qi
        if chosen is None:  # rounding left u above the last partial sum
            chosen, acc = last, acc - q[last]
        explored = u >= acc + (1.0 - eps) * p[chosen]
        return Draw(self.actions[chosen], explored, eps, p, q, self.reinforcement())

    def update(self, action: str | int, status: Status | str) -> None:
        """Apply eqs. (8), (10) and (9) after ``action`` ended with ``status``."""
        i = self.index(action)
        try:
            st = Status(status)
        except ValueError:
            raise LearningError(
                f"primitive task {self.task} action {self.actions[i]}",
                f"unknown status {status!r} (success, failure or error)",
            ) from None
        y = 1.0 if st is Status.SUCCESS else 0.0
        n_i = self._trials[i]
        self._estimates[i] += (y - self._estimates[i]) / (n_i + 1)  # eq. (8)
        self._trials[i] = n_i + 1
        if st is Status.ERROR:
            self._errors[i] += 1
        lam = self.reinforcement()  # eq. (10) from the current estimates
        n = self._steps
        self._probabilities = [
            p + (lam_i - p) / (n + 1)  # eq. (9), standard form
            for p, lam_i in zip(self._probabilities, lam, strict=True)
        ]
        self._steps = n + 1

    # -- persistence ---------------------------------------------------------
    def to_dict(self) -> TaskState:
        return {
            "task": self.task,
            "rho": self.rho,
            "exploration": self.exploration,
            "steps": self._steps,
            "actions": [
                {
                    "name": name,
                    "cost": self.costs[i],
                    "estimate": self._estimates[i],
                    "trials": self._trials[i],
                    "errors": self._errors[i],
                    "probability": self._probabilities[i],
                }
                for i, name in enumerate(self.actions)
            ],
        }

    @classmethod
    def from_dict(cls, data: Any) -> ActionLearner:
        """Rebuild a learner saved by :meth:`to_dict`; raise :class:`LearningError`."""
        if not isinstance(data, Mapping):
            raise LearningError("learning state", "a task state must be a JSON object")
        task = data.get("task")
        if not isinstance(task, str) or not task:
            raise LearningError("learning state", "task state without a 'task' name")
        where = f"learning state of {task}"
        missing_keys = {"rho", "exploration", "steps", "actions"} - set(data)
        if missing_keys:
            raise LearningError(where, f"lacks {', '.join(sorted(missing_keys))}")
        rows = data.get("actions")
        if not isinstance(rows, list) or not rows:
            raise LearningError(where, "'actions' must be a non-empty list")
        for row in rows:
            if not isinstance(row, Mapping):
                raise LearningError(where, "each action must be a JSON object")
            missing = {"name", "cost", "estimate", "trials", "errors", "probability"} - set(row)
            if missing:
                raise LearningError(where, f"action entry lacks {', '.join(sorted(missing))}")
        learner = cls(
            task,
            [r["name"] for r in rows],
            [r["cost"] for r in rows],
            data["rho"],
            [r["estimate"] for r in rows],
            data["exploration"],
        )
        trials, errors = [], []
        for r in rows:
            for key, acc in (("trials", trials), ("errors", errors)):
                v = r[key]
                if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                    raise LearningError(
                        f"{where} action {r['name']}", f"{key} must be a non-negative integer"
                    )
                acc.append(v)
        if any(e > t for e, t in zip(errors, trials, strict=True)):
            raise LearningError(where, "an action has more errors than trials")
        probs = [_finite(r["probability"], where, "probability", 0.0) for r in rows]
        if abs(sum(probs) - 1.0) > _SUM_TOLERANCE:
            raise LearningError(where, f"probabilities sum to {sum(probs)!r}, not 1")
        steps = data.get("steps")
        if isinstance(steps, bool) or not isinstance(steps, int) or steps != sum(trials):
            raise LearningError(
                where, f"steps {steps!r} is not the sum of the trials {sum(trials)}"
            )
        learner._trials = trials
        learner._errors = errors
        learner._probabilities = probs
        learner._steps = steps
        return learner

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ActionLearner):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]  # mutable


class LearningState:
    """The learners of all primitive tasks of a net, saved and restored as one
    JSON object ``{"format": "rtm-learning-state", "version": 1, "tasks": {...}}``."""

    def __init__(self, learners: Mapping[str, ActionLearner] | None = None) -> None:
        self.learners: dict[str, ActionLearner] = dict(learners or {})

    def __getitem__(self, task: str) -> ActionLearner:
        try:
            return self.learners[task]
        except KeyError:
            raise LearningError(f"primitive task {task}", "has no learning state") from None

    def probabilities(self) -> dict[str, dict[str, float]]:
        return {
            t: dict(zip(a.actions, a.probabilities, strict=True)) for t, a in self.learners.items()
        }

    def to_dict(self) -> LearningStateDoc:
        return {
            "format": STATE_FORMAT,
            "version": STATE_VERSION,
            "tasks": {t: a.to_dict() for t, a in self.learners.items()},
        }

    @classmethod
    def from_dict(cls, data: Any) -> LearningState:
        if not isinstance(data, Mapping) or data.get("format") != STATE_FORMAT:
            raise LearningError("learning state", f"not an {STATE_FORMAT!r} document")
        if data.get("version") != STATE_VERSION:
            raise LearningError("learning state", f"unsupported version {data.get('version')!r}")
        tasks = data.get("tasks")
        if not isinstance(tasks, Mapping):
            raise LearningError("learning state", "'tasks' must be a JSON object")
        learners = {}
        for name, entry in tasks.items():
            learner = ActionLearner.from_dict(entry)
            if learner.task != name:
                raise LearningError(
                    f"learning state of {name}", f"entry names task {learner.task!r}"
                )
            learners[name] = learner
        return cls(learners)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, LearningState):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]

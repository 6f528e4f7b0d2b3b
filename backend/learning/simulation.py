"""Deterministic (seeded) simulation of the learning scheme of eqs. (8)-(10).

A primitive task is played against its actions with *known* reliabilities:
at each episode the learner samples an action from p, the outcome is drawn
(success with probability R_i; otherwise error with probability
``error_share`` of the failure mass, else failure), and the learner updates.
The same seed gives the same curves bit for bit.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from backend.learning.automaton import ActionLearner, LearningError, Status


@dataclass(frozen=True)
class CurvePoint:
    """The learner after one episode."""

    episode: int
    action: str
    status: Status
    estimates: dict[str, float]
    probabilities: dict[str, float]

    def to_dict(self) -> dict[str, object]:
        """The point as ``rtm learn`` prints it in a task's ``curves``."""
        return {
            "episode": self.episode,
            "action": self.action,
            "status": self.status.value,
            "estimates": self.estimates,
            "probabilities": self.probabilities,
        }


def draw_status(reliability: float, error_share: float, rng: np.random.Generator) -> Status:
    """Success with probability ``reliability``; the rest split into error
    (fraction ``error_share``) and failure."""
    u = float(rng.random())
    if u < reliability:
        return Status.SUCCESS
    if error_share > 0.0 and float(rng.random()) < error_share:
        return Status.ERROR
    return Status.FAILURE


def simulate_task(
    learner: ActionLearner,
    reliabilities: Sequence[float],
    episodes: int,
    rng: np.random.Generator,
    error_share: float = 0.0,
) -> list[CurvePoint]:
    """Run ``episodes`` selections and updates of ``learner`` (modified in place).

    Args:
        learner: the learner of the primitive task.
        reliabilities: the true R_i of each action, in the learner's order.
        episodes: how many times the primitive task runs (>= 0).
        rng: the injected generator (seed it for determinism).
        error_share: fraction of unsuccessful runs reported as ``error``.

    Returns:
        One :class:`CurvePoint` per episode.
    """
    where = f"primitive task {learner.task}"
    if len(reliabilities) != len(learner.actions):
        raise LearningError(
            where, f"{len(reliabilities)} reliabilities for {len(learner.actions)} actions"
        )
    for name, r in zip(learner.actions, reliabilities, strict=True):
        if not 0.0 <= float(r) <= 1.0:
            raise LearningError(f"{where} action {name}", f"reliability {r!r} is not in [0, 1]")
    if not 0.0 <= error_share <= 1.0:
        raise LearningError(where, f"error share {error_share!r} is not in [0, 1]")
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 0:
        raise LearningError(where, f"episodes must be a non-negative integer, got {episodes!r}")
    truth = dict(zip(learner.actions, (float(r) for r in reliabilities), strict=True))
    curve: list[CurvePoint] = []
    for k in range(1, episodes + 1):
        action = learner.choose(rng)
        status = draw_status(truth[action], error_share, rng)
        learner.update(action, status)
        curve.append(
            CurvePoint(
                episode=k,
                action=action,
                status=status,
                estimates=dict(zip(learner.actions, learner.estimates, strict=True)),
                probabilities=dict(zip(learner.actions, learner.probabilities, strict=True)),
            )
        )
    return curve

"""Learning the optimal translations of primitive tasks (paper III.C, eqs. 8-10)
and, beyond the paper, Q-learning at the free-choice decision points of a net."""

from backend.learning.automaton import (
    STATE_FORMAT,
    ActionLearner,
    Draw,
    LearningError,
    LearningState,
    Status,
)
from backend.learning.qlearning import (
    DecisionPoint,
    Episode,
    QLearner,
    TaskOutcome,
    decision_points,
    run_episode,
    train,
)
from backend.learning.simulation import CurvePoint, draw_status, simulate_task

__all__ = [
    "STATE_FORMAT",
    "ActionLearner",
    "CurvePoint",
    "DecisionPoint",
    "Draw",
    "Episode",
    "LearningError",
    "LearningState",
    "QLearner",
    "Status",
    "TaskOutcome",
    "decision_points",
    "draw_status",
    "run_episode",
    "simulate_task",
    "train",
]

"""How ``rtm run`` chooses its actions: the same policies as a service run
(``learned`` by default, ``highest_reliability``, ``first``), with the
learning state loaded from and saved back to ``--state FILE`` (the
``rtm-learning-state`` format of ``rtm learn --save-state``, which
``rtm evaluate --policy learned --state`` reads too; the JSON of the
service's learning view, ``GET /api/nets/{id}/learning``, is read as well,
so a headless run can go on from what the service learned)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from pydantic import ValidationError

from backend.commands._common import UsageError
from backend.commands.evaluate import load_state
from backend.commands.learn import _save
from backend.executor.policy import FirstActionPolicy, HighestReliabilityPolicy, SelectionPolicy
from backend.learning.automaton import (
    STATE_FORMAT,
    STATE_VERSION,
    LearningError,
    LearningState,
    TaskState,
)
from backend.petri.document import NetDocument
from backend.petri.errors import NetError
from backend.petri.limits import loads_json
from backend.services.learning_policy import LearningPolicy, LearningView, NetLearners

POLICIES = ("learned", "highest_reliability", "first")


def add_policy_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--policy",
        choices=POLICIES,
        default="learned",
        help="action selection: the learning automaton of eqs. 8-10 (default, as in the "
        "service), the highest declared reliability, or the first declared action",
    )
    p.add_argument(
        "--exploration",
        type=float,
        default=1.0,
        help="c of the learner's decaying exploration c/sqrt(n+1) (default 1; 0 = the "
        "paper's scheme exactly)",
    )
    p.add_argument(
        "--state",
        metavar="FILE",
        help="learning state to start from (created if missing) and saved back after the run",
    )


def learning_view_states(view: LearningView, exploration: float) -> dict[str, TaskState]:
    """Task -> ``ActionLearner.to_dict`` form of the service's learning view
    (``GET /api/nets/{id}/learning``: rho, and per task its steps and per
    action cost, estimate, trials, errors, probability); the view carries
    no exploration, so the run's is used."""
    return {
        task: {
            "task": task,
            "rho": view.rho,
            "exploration": exploration,
            "steps": entry.steps,
            "actions": [
                {
                    "name": a.name,
                    "cost": a.cost,
                    "estimate": a.estimate,
                    "trials": a.trials,
                    "errors": a.errors,
                    "probability": a.probability,
                }
                for a in entry.actions
            ],
        }
        for task, entry in view.tasks.items()
    }


def _stored_states(path: str, exploration: float) -> dict[str, TaskState]:
    """The learners saved in ``path``: an ``rtm-learning-state`` file, or the
    JSON of the service's learning view of the net."""
    try:
        data = loads_json(Path(path).read_text(encoding="utf-8"), path)
    except (OSError, UnicodeDecodeError, NetError):
        data = None  # load_state names the problem
    if isinstance(data, dict) and "format" not in data and "rho" in data and "tasks" in data:
        try:
            states = learning_view_states(LearningView.model_validate(data), exploration)
            LearningState.from_dict(
                {"format": STATE_FORMAT, "version": STATE_VERSION, "tasks": states}
            )
        except (ValidationError, LearningError) as err:
            raise UsageError(f"{path}: not a learning view of the service ({err})") from None
        return states
    return {t: a.to_dict() for t, a in load_state(path).learners.items()}


class RunPolicy:
    """The selection policy of one ``rtm run`` and, when learning, its learners."""

    def __init__(self, args: argparse.Namespace, doc: NetDocument) -> None:
        self.name: str = args.policy
        self.state_path: str | None = args.state
        self.learners: NetLearners | None = None
        if not (math.isfinite(args.exploration) and args.exploration >= 0):
            raise UsageError(f"--exploration must be a finite number >= 0, got {args.exploration}")
        if self.name != "learned":
            if args.state:
                raise UsageError("--state is only used with --policy learned")
            self.policy: SelectionPolicy = (
                FirstActionPolicy() if self.name == "first" else HighestReliabilityPolicy()
            )
            return
        stored = None
        if args.state and Path(args.state).exists():
            stored = _stored_states(args.state, args.exploration)
        self.learners = NetLearners("rtm run", doc, stored, args.exploration)
        for task, saved in (stored or {}).items():
            kept = self.learners.learners.get(task)
            if kept is None:
                raise UsageError(
                    f"{args.state}: learning state of {task}: not a primitive task of this "
                    "net (a state of another net?)"
                )
            if kept.to_dict() != saved:
                raise UsageError(
                    f"{args.state}: learning state of {task}: its actions, costs or rho do "
                    "not match the net's (saved for another net, or before an edit)"
                )
        self.policy = LearningPolicy(self.learners)

    def save(self) -> str | None:
        """Write the learners back to ``--state`` (atomically); the path, if any."""
        if self.learners is None or not self.state_path:
            return None
        _save(LearningState(self.learners.learners), self.state_path)
        return self.state_path

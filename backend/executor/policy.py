"""Selection of the primitive action that translates a primitive task.

Paper III.B: "each time a primitive task is ready to be executed, the first
step consists of selecting which of its translating primitive actions will
actually run", and after each run the success/failure status updates the
estimates (eqs. 8-10, implemented by the learning layer). The executor only
knows the :class:`SelectionPolicy` protocol; the services layer adapts the
learning automaton to it.
"""

from __future__ import annotations

import random
from collections.abc import Sequence
from typing import Protocol, runtime_checkable

from backend.petri.interpretation import PrimitiveAction


@runtime_checkable
class SelectionPolicy(Protocol):
    """Chooses a primitive action and learns from its outcome."""

    def choose(
        self, task_place: str, actions: Sequence[PrimitiveAction], rng: random.Random
    ) -> str:
        """Name of the action to run for one token entering ``task_place``."""
        ...

    def update(
        self, task_place: str, action_name: str, status: str, measured_cost: float | None
    ) -> None:
        """Learn from a finished action: status is success, failure or error."""
        ...


class HighestReliabilityPolicy:
    """The fixed default: the action with the highest declared reliability,
    ties broken by the lower declared cost, then by declaration order.

    It never draws from ``rng`` and ignores updates, so a run with it is
    reproducible whatever the seed.
    """

    def choose(
        self, task_place: str, actions: Sequence[PrimitiveAction], rng: random.Random
    ) -> str:
        best = min(enumerate(actions), key=lambda ia: (-ia[1].reliability, ia[1].cost, ia[0]))
        return best[1].name

    def update(
        self, task_place: str, action_name: str, status: str, measured_cost: float | None
    ) -> None:
        return None


class FirstActionPolicy:
    """Always the first declared action (the designer's preferred one)."""

    def choose(
        self, task_place: str, actions: Sequence[PrimitiveAction], rng: random.Random
    ) -> str:
        return actions[0].name

    def update(
        self, task_place: str, action_name: str, status: str, measured_cost: float | None
    ) -> None:
        return None

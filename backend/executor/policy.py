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
from typing import NamedTuple, Protocol, runtime_checkable

from backend.executor.records import Selection
from backend.petri.interpretation import PrimitiveAction


class Choice(NamedTuple):
    """The action a policy chose and how (written into the ``dispatched`` record)."""

    action: str
    selection: Selection


@runtime_checkable
class SelectionPolicy(Protocol):
    """Chooses a primitive action and learns from its outcome."""

    def choose(
        self, task_place: str, actions: Sequence[PrimitiveAction], rng: random.Random
    ) -> Choice:
        """The action to run for one token entering ``task_place``, and why."""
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

    def __init__(self) -> None:
        self._made: dict[tuple[str, str], Choice] = {}

    def choose(
        self, task_place: str, actions: Sequence[PrimitiveAction], rng: random.Random
    ) -> Choice:
        best = min(enumerate(actions), key=lambda ia: (-ia[1].reliability, ia[1].cost, ia[0]))[1]
        key = (task_place, best.name)
        found = self._made.get(key)  # one frozen Selection per task: dispatches are hot
        if found is None:
            why = f"highest declared reliability R = {best.reliability:g}"
            if len(actions) > 1:
                why += f" of {len(actions)} alternatives (ties: lower cost, then declared first)"
            found = self._made[key] = Choice(
                best.name, Selection(policy="highest_reliability", draw="fixed", reason=why)
            )
        return found

    def update(
        self, task_place: str, action_name: str, status: str, measured_cost: float | None
    ) -> None:
        return None


class FirstActionPolicy:
    """Always the first declared action (the designer's preferred one)."""

    _SELECTION = Selection(policy="first", draw="fixed", reason="the first declared action")

    def choose(
        self, task_place: str, actions: Sequence[PrimitiveAction], rng: random.Random
    ) -> Choice:
        return Choice(actions[0].name, self._SELECTION)

    def update(
        self, task_place: str, action_name: str, status: str, measured_cost: float | None
    ) -> None:
        return None

"""What runs a primitive action and what hears its reports (paper II.B, IV.B).

A primitive action is requested by the executor and run elsewhere (in the
process, on a PN Task Server, as a ROS 2 action); while it runs it reports
that it started, the events it saw and, once, how it finished: "success",
"failure" or "error" (paper II.B: a primitive task has a successful exit and
exits upon an error situation). The executor hears those reports through an
:class:`ActionListener`; the task server clients deliver them, the end of a
run as one :class:`ActionOutcome`. Both sides import these structural
protocols and the outcome from here, so neither imports the other.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal, Protocol

from pydantic import JsonValue

ActionStatus = Literal["success", "failure", "error"]
"""How a primitive action ended; each status routes to its exit transitions."""

ActionParameters = Mapping[str, JsonValue]
"""An action's parameters as the net declares them: name -> JSON value."""


@dataclass(frozen=True)
class ActionOutcome:
    """How one run of a primitive action ended, as its runner reports it.

    The fields are the run record's (``action_finished``) of the same names.

    Attributes:
        status: success, failure or error (paper II.B); the interpreter
            refuses any other.
        duration_s: how long the action ran, when the runner measured it.
        cost: the action's cost C_i of this run (eq. 5), when it reports one.
        message: a line for people (why it failed, "simulated", ...).
    """

    status: ActionStatus
    duration_s: float | None = None
    cost: float | None = None
    message: str | None = None


class ActionRequest(Protocol):
    """What a runner needs of a request (the executor's ``Dispatch``)."""

    request_id: str
    task: str
    action: str
    server: str | None
    parameters: ActionParameters


class ActionListener(Protocol):
    """Receives the reports of running actions (called in the event loop)."""

    def action_started(self, request_id: str) -> None: ...

    def action_event(self, request_id: str, event: str) -> None: ...

    def action_finished(self, request_id: str, outcome: ActionOutcome) -> None: ...

"""The errors a service raises; the API turns each class into one status
code (``backend/api/errors.py``), the CLI into a message and exit code 2.

A service says what went wrong in its own terms -- the run is in the wrong
state, the net refuses the operation, a task server cannot be reached --
never which HTTP status that is.
"""

from __future__ import annotations

from typing import ClassVar

from pydantic import JsonValue


class ServiceError(Exception):
    """Base: ``code`` (a stable word for clients), the message and the
    element at fault (``run r1``, ``task server arm``) with the problem."""

    code: ClassVar[str] = "error"

    def __init__(
        self,
        message: str,
        element: str | None = None,
        problem: str | None = None,
        code: str | None = None,
        **extra: JsonValue,
    ) -> None:
        super().__init__(message)
        self.message = message
        self.element = element
        self.problem = problem
        if code is not None:
            self.code = code
        self.extra = extra

    def to_dict(self) -> dict[str, JsonValue]:
        """The JSON error body's fields (None ones left out, ``extra`` after
        them: what a client may act on, such as a run's ``state``)."""
        named = {"element": self.element, "problem": self.problem}
        return {
            "code": self.code,
            "message": self.message,
            **{k: v for k, v in named.items() if v is not None},
            **self.extra,
        }


class StateConflict(ServiceError):
    """The object is in a state that does not allow the operation (a run
    already running, a net whose runs are live)."""

    code = "conflict"


class Refused(ServiceError):
    """The operation is well-formed but the net or run refuses it (a token
    change outside a control place, a conflict set that is not exclusive)."""

    code = "refused"


class Unavailable(ServiceError):
    """Something the operation needs cannot be reached (a task server)."""

    code = "unavailable"


class TimedOut(ServiceError):
    """The operation did not finish in its time (a synchronous analysis)."""

    code = "timeout"


class Failed(ServiceError):
    """The operation ran and failed for a reason that is not bad input."""

    code = "failed"

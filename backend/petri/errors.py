"""Errors of the net layer. Each names the element at fault and the problem."""

from __future__ import annotations


class NetError(ValueError):
    """Bad net input: names the element (``element``) and the problem (``problem``).

    ``str(err)`` is a one-line message suitable for a CLI (exit code 2) or a
    JSON error body (HTTP 4xx).
    """

    def __init__(self, element: str | None, problem: str) -> None:
        self.element = element
        self.problem = problem
        super().__init__(f"{element}: {problem}" if element else problem)

    def to_dict(self) -> dict[str, str | None]:
        return {"element": self.element, "problem": self.problem, "message": str(self)}


class NotEnabled(Exception):
    """Raised by :func:`backend.petri.semantics.fire` when the transition is not enabled."""

    def __init__(self, transition: str, reason: str) -> None:
        self.transition = transition
        self.reason = reason
        super().__init__(f"transition {transition!r} is not enabled: {reason}")

"""The one state-limit signal of every state-space search (reachability,
coverability-backed reports, the GSPN state space)."""

from __future__ import annotations

from typing import Any

MAX_STATES = 5_000_000
"""Markings explored before an analysis stops (exit code 3 in the CLI)."""


class StateLimitReached(Exception):
    """A search met its ``max_states``; the caller reports a partial result (exit 3).

    Attributes:
        max_states: the limit that was met (also as ``limit``).
        partial: what was found up to the limit, when the search keeps it
            (the reachability graph's :class:`StateSpace`), else None.
    """

    def __init__(
        self, max_states: int, partial: Any = None, what: str = "reachable markings"
    ) -> None:
        found = ""
        if partial is not None:
            found = f" ({partial.n_states} states, {partial.n_edges} edges so far)"
        super().__init__(f"state limit max_states={max_states} reached: more {what}{found}")
        self.max_states = max_states
        self.partial = partial

    @property
    def limit(self) -> int:
        return self.max_states

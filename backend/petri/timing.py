"""GSPN timing beside the structure (Ajmone Marsan et al. 1995, ch. 2;
Viswanadham and Narahari 1992, ch. 7).

Transition-timed GSPN: a timed transition fires after an exponential delay of
rate ``rate_per_s`` (single server, or infinite server: rate times enabling
degree); an immediate transition fires in zero time, chosen among enabled
immediate transitions of the highest priority with probability proportional
to ``weight`` (random switch). The paper's P-timed view puts an exponential
sojourn on primitive-task places (``places``); the mapping to the transition
form is done by the GSPN analysis.
"""

from __future__ import annotations

from enum import StrEnum

from pydantic import Field, model_validator

from backend.petri.frozen import FrozenModel
from backend.petri.net import ElementId


class TransitionKind(StrEnum):
    TIMED = "timed"
    IMMEDIATE = "immediate"


class ServerSemantics(StrEnum):
    SINGLE = "single"
    INFINITE = "infinite"


class TransitionTiming(FrozenModel):
    kind: TransitionKind = TransitionKind.TIMED
    rate_per_s: float | None = Field(default=None, gt=0.0)
    server: ServerSemantics = ServerSemantics.SINGLE
    weight: float | None = Field(default=None, gt=0.0)
    priority: int = Field(default=1, ge=1)

    @model_validator(mode="after")
    def _consistent(self) -> TransitionTiming:
        if self.kind is TransitionKind.TIMED:
            if self.weight is not None:
                raise ValueError("a timed transition takes a rate, not a weight")
        elif self.rate_per_s is not None:
            raise ValueError("an immediate transition takes a weight, not a rate")
        return self


class PlaceTiming(FrozenModel):
    """P-timed model: exponential sojourn of rate ``rate_per_s`` in the place."""

    rate_per_s: float = Field(gt=0.0)


class Timing(FrozenModel):
    transitions: dict[ElementId, TransitionTiming] = Field(default_factory=dict)
    places: dict[ElementId, PlaceTiming] = Field(default_factory=dict)

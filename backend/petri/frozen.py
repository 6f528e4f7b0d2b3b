"""The one base of rtm's value models: unknown keys refused, values frozen.

Every part of a net document, every configuration file, run record and
task-server message is a value (house rule 1: structure, state and rule
apart; a marking or a record never changes once made), and a key the model
does not know is an error at the boundary (house rule 3), never silently
dropped.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class FrozenModel(BaseModel):
    """A pydantic model that refuses unknown keys and cannot be changed."""

    model_config = ConfigDict(extra="forbid", frozen=True)

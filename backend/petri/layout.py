"""Layout: where things are drawn, kept apart from the structure.

Besides positions, waypoints and label offsets, the layout keeps the editor's
folds: concurrent branches drawn as one macro-place (paper II.C, Fig. 1 b,
where the branches between the fork t1 and the join t4 become the
macro-place (p2 p4) || (p3 p5)). A fold is presentation only: the net, its
marking and every analysis see the members, never the macro-place.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, model_validator

from backend.petri.errors import NetError
from backend.petri.net import ElementId


class Point(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    x: float
    y: float


FoldMembers = Annotated[tuple[ElementId, ...], Field(min_length=1)]


class Layout(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    nodes: dict[ElementId, Point] = Field(default_factory=dict, description="node id -> centre")
    arcs: dict[ElementId, tuple[Point, ...]] = Field(
        default_factory=dict, description="arc id -> waypoints"
    )
    labels: dict[ElementId, Point] = Field(
        default_factory=dict, description="element id -> label offset from the node"
    )
    folds: dict[ElementId, FoldMembers] = Field(
        default_factory=dict,
        description=(
            "macro-place id -> the places and transitions folded into it "
            "(drawn as one macro-place at their centroid; paper II.C, Fig. 1 b)"
        ),
    )

    @model_validator(mode="after")
    def _folds_are_disjoint(self) -> Layout:
        """A node is drawn once: in at most one fold, once, and never as a fold's own id."""
        owner: dict[str, str] = {}
        for fold, members in self.folds.items():
            for m in members:
                if m == fold:
                    raise NetError(f"fold {fold}", "a fold cannot contain itself")
                if m in owner:
                    where = "twice" if owner[m] == fold else f"also in fold {owner[m]}"
                    raise NetError(f"fold {fold}", f"member {m} is listed {where}")
                owner[m] = fold
        for fold in self.folds:
            if fold in owner:
                raise NetError(f"fold {fold}", f"is a member of fold {owner[fold]}")
        return self

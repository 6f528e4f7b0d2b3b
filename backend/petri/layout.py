"""Layout: where things are drawn, kept apart from the structure."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from backend.petri.net import ElementId


class Point(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    x: float
    y: float


class Layout(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    nodes: dict[ElementId, Point] = Field(default_factory=dict, description="node id -> centre")
    arcs: dict[ElementId, tuple[Point, ...]] = Field(
        default_factory=dict, description="arc id -> waypoints"
    )
    labels: dict[ElementId, Point] = Field(
        default_factory=dict, description="element id -> label offset from the node"
    )

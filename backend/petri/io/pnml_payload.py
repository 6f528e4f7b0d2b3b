"""The ``<toolspecific tool="rtm" version="1">`` block of an rtm PNML file.

Standard PNML (ISO/IEC 15909-2, P/T net type) carries ids, names, initial
markings, arc weights and positions. Everything else rtm needs travels as one
JSON object in the text of a net-level toolspecific block; readers that do
not know the tool ignore it, as the standard prescribes. JSON is loss-free
(floats, any Unicode, control characters) and written ASCII-only, so it
survives XML unchanged.

Keys (all optional except ``name``; absent means the default):

- ``name``, ``description``: the document's name and description.
- ``ids``: PNML id -> rtm id, for ids that are not XML NCNames (spaces,
  control characters...) or that clash across places/transitions/arcs and
  were therefore renamed in the file.
- ``names``: element id -> exact name, for names XML text would change
  (surrounding whitespace, carriage returns, characters XML 1.0 forbids).
- ``places``: place id -> ``{"role": ..., "capacity": ...}`` when not the
  default (resource, no capacity).
- ``inhibitor_arcs``: ids of inhibitor arcs (written as plain arcs in PNML).
- ``empty_arc_paths``: ids of arcs whose layout entry is an empty path.
- ``labels``: the layout's label offsets.
- ``folds``: the layout's folds (macro-place id -> folded places and transitions).
- ``interpretation``, ``timing``: the robotic-task interpretation and the
  GSPN timing, as in the JSON document.
"""

from __future__ import annotations

import json

from pydantic import Field, ValidationError

from backend.petri.errors import NetError
from backend.petri.frozen import FrozenModel
from backend.petri.interpretation import Interpretation
from backend.petri.layout import Point
from backend.petri.limits import loads_json
from backend.petri.net import PlaceRole
from backend.petri.timing import Timing

__all__ = ["RTM_TOOL", "RTM_TOOL_VERSION", "PlaceExtra", "RtmPayload", "parse_payload"]

RTM_TOOL = "rtm"
RTM_TOOL_VERSION = "1"


class PlaceExtra(FrozenModel):
    """What standard PNML cannot say about a place."""

    role: PlaceRole = PlaceRole.RESOURCE
    capacity: int | None = Field(default=None, ge=1)


class RtmPayload(FrozenModel):
    """The JSON object inside the rtm toolspecific block (see module docstring)."""

    name: str
    description: str = ""
    ids: dict[str, str] = Field(default_factory=dict)
    names: dict[str, str] = Field(default_factory=dict)
    places: dict[str, PlaceExtra] = Field(default_factory=dict)
    inhibitor_arcs: tuple[str, ...] = ()
    empty_arc_paths: tuple[str, ...] = ()
    labels: dict[str, Point] = Field(default_factory=dict)
    folds: dict[str, tuple[str, ...]] = Field(default_factory=dict)
    interpretation: Interpretation = Field(default_factory=Interpretation)
    timing: Timing = Field(default_factory=Timing)

    def to_text(self) -> str:
        """Compact ASCII-only JSON, defaults left out."""
        data = self.model_dump(mode="json", exclude_defaults=True)
        data["name"] = self.name  # always present: it marks the block as ours
        return json.dumps(data, ensure_ascii=True, separators=(",", ":"), allow_nan=False)


def parse_payload(text: str, version: str | None, line: int) -> RtmPayload:
    """Read the block's JSON text; raise :class:`NetError` naming the block."""
    where = f"toolspecific rtm (line {line})"
    if version != RTM_TOOL_VERSION:
        raise NetError(
            where, f"version {version!r} is not supported (this rtm reads {RTM_TOOL_VERSION!r})"
        )
    try:
        data = loads_json(text, where)
    except NetError as err:
        raise NetError(where, f"invalid JSON payload: {err.problem}") from None
    if not isinstance(data, dict):
        raise NetError(where, "the payload must be a JSON object")
    try:
        return RtmPayload.model_validate(data)
    except ValidationError as err:
        first = err.errors()[0]
        loc = ".".join(str(k) for k in first["loc"])
        msg = str(first["msg"]).removeprefix("Value error, ")
        raise NetError(where, f"{loc}: {msg}" if loc else msg) from None

"""Request bodies and the public shapes of what the API returns."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, JsonValue

from backend.services import NetRecord


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid")


class NetUpdate(_Body):
    base_revision: int = Field(ge=1)
    document: dict[str, JsonValue] = Field(description="the net document (docs/net.schema.json)")


class RestoreRequest(_Body):
    revision: int = Field(ge=1)


class ConditionCheck(_Body):
    condition: str = Field(max_length=10_000)
    events: list[str] | None = None


class NetSize(BaseModel):
    places: int
    transitions: int
    arcs: int


class NetSummary(BaseModel):
    """One net of ``GET /api/nets``: its newest revision, without the document."""

    id: str
    name: str
    revision: int
    created_at: float
    updated_at: float
    size: NetSize = Field(description="the Open dialog tells nets of one name apart by size too")


class NetView(NetSummary):
    """A net with its document (``docs/net.schema.json``)."""

    document: dict[str, JsonValue] = Field(
        description="the net document (docs/net.schema.json), as stored"
    )


class Revision(BaseModel):
    """One saved revision of ``GET /api/nets/{id}/history``."""

    model_config = ConfigDict(from_attributes=True)

    revision: int
    saved_at: float
    note: str
    name: str


def _size(document: dict[str, JsonValue]) -> NetSize:
    """Element counts of a stored (validated) document's ``net``."""
    net = document.get("net")
    lists = net if isinstance(net, dict) else {}
    return NetSize(
        **{k: len(v) if isinstance(v := lists.get(k), list) else 0 for k in NetSize.model_fields}
    )


def net_summary(rec: NetRecord) -> NetSummary:
    head = {name: getattr(rec, name) for name in NetSummary.model_fields if name != "size"}
    return NetSummary(**head, size=_size(rec.document))


def net_public(rec: NetRecord) -> NetView:
    return NetView(**dict(net_summary(rec)), document=rec.document)

"""Request bodies and the public shapes of what the API returns."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from backend.services import NetRecord


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid")


class NetUpdate(_Body):
    base_revision: int = Field(ge=1)
    document: dict[str, Any]


class RestoreRequest(_Body):
    revision: int = Field(ge=1)


class ConditionCheck(_Body):
    condition: str = Field(max_length=10_000)
    events: list[str] | None = None


class JobRequest(_Body):
    kind: str
    params: dict[str, Any] = Field(default_factory=dict)


class AnalysisParams(_Body):
    max_states: int | None = Field(default=None, ge=1)
    max_nodes: int | None = Field(default=None, ge=1)


def net_summary(rec: NetRecord) -> dict[str, Any]:
    return {
        "id": rec.id,
        "name": rec.name,
        "revision": rec.revision,
        "created_at": rec.created_at,
        "updated_at": rec.updated_at,
    }


def net_public(rec: NetRecord) -> dict[str, Any]:
    return {**net_summary(rec), "document": rec.document}

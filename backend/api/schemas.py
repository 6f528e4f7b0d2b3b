"""Request bodies and the public shapes of what the API returns."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, JsonValue

from backend.services import NetRecord
from backend.services.jobs import Job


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


class JobView(BaseModel):
    """An analysis job: its state, progress and, once done, its result (the
    kind's result model of the catalogue) or its error."""

    job_id: str
    kind: str
    net_id: str
    state: Literal["queued", "running", "done", "failed", "cancelled"]
    progress: dict[str, JsonValue]
    result: JsonValue = None
    error: dict[str, JsonValue] | None = None

    @classmethod
    def of(cls, job: Job) -> JobView:
        return cls.model_validate(job.public())


def net_summary(rec: NetRecord) -> dict[str, Any]:
    return {
        "id": rec.id,
        "name": rec.name,
        "revision": rec.revision,
        "created_at": rec.created_at,
        "updated_at": rec.updated_at,
        # The Open dialog tells nets of one name apart by their size too.
        "size": {
            k: len(rec.document.get("net", {}).get(k, []))
            for k in ("places", "transitions", "arcs")
        },
    }


def net_public(rec: NetRecord) -> dict[str, Any]:
    return {**net_summary(rec), "document": rec.document}

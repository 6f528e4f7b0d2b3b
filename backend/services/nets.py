"""Nets: validated documents in the store, with revisions, import and export."""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, JsonValue

from backend.petri.conditions import parse_condition
from backend.petri.document import NetDocument, document_from_dict
from backend.petri.errors import NetError
from backend.petri.io import first_char, load_net_text
from backend.store import NetRecord, RevisionRow, Store


def _to_dict(doc: NetDocument) -> dict[str, JsonValue]:
    return doc.model_dump(mode="json")


class NetService:
    """The stored nets: every document validated before it is written."""

    def __init__(self, store: Store) -> None:
        self.store = store

    def list(self) -> list[NetRecord]:
        return self.store.list_nets()

    def get(self, net_id: str, revision: int | None = None) -> NetRecord:
        """A net's newest revision, or ``revision``; NotFound names it."""
        return self.store.get_net(net_id, revision)

    def delete(self, net_id: str) -> None:
        self.store.delete_net(net_id)

    def history(self, net_id: str) -> list[RevisionRow]:
        return self.store.history(net_id)

    def restore(self, net_id: str, revision: int) -> NetRecord:
        """Write ``revision``'s document as the newest revision."""
        return self.store.restore(net_id, revision)

    def validate(self, data: object) -> NetDocument:
        return document_from_dict(data)

    def create(self, data: object, note: str = "created") -> NetRecord:
        doc = self.validate(data)
        return self.store.create_net(_to_dict(doc), note=note)

    def update(self, net_id: str, base_revision: int, data: object) -> NetRecord:
        doc = self.validate(data)
        return self.store.update_net(net_id, base_revision, _to_dict(doc))

    def import_text(self, body: bytes, content_type: str) -> NetRecord:
        kind = content_type.split(";")[0].strip().lower()
        if kind in ("application/json", "text/json"):
            if first_char(body) != "{":
                raise NetError("body", "Content-Type says JSON but the body is not a JSON object")
        elif kind in ("application/xml", "text/xml", "application/pnml+xml"):
            if first_char(body) != "<":
                raise NetError("body", "Content-Type says XML but the body does not start with '<'")
        else:
            raise NetError(
                "Content-Type", f"{kind or 'none'}: send application/xml (PNML) or application/json"
            )
        doc = load_net_text(body, "body")
        return self.store.create_net(_to_dict(doc), note="imported")

    def document(self, net_id: str, revision: int | None = None) -> NetDocument:
        return document_from_dict(self.store.get_net(net_id, revision).document)

    def export(self, net_id: str, fmt: str) -> tuple[str, str]:
        """Return (text, media type) of the net in ``fmt`` ('pnml' or 'json')."""
        doc = self.document(net_id)
        if fmt == "pnml":
            from backend.petri.io.pnml import document_to_pnml

            return document_to_pnml(doc), "application/xml"
        if fmt == "json":
            from backend.petri.document import document_to_json

            return document_to_json(doc), "application/json"
        raise NetError("format", f"unknown export format {fmt!r}; choose pnml or json")

    def seed_examples(self, folder: Path) -> list[str]:
        """Load every example net of ``folder`` (on first start only)."""
        created = []
        for path in sorted(folder.glob("*.json")):
            doc = load_net_text(path.read_bytes(), str(path))
            rec = self.store.create_net(
                _to_dict(doc), net_id=path.stem, note=f"example {path.name}"
            )
            created.append(rec.id)
        return created


class ConditionError(BaseModel):
    """What is wrong with a condition: the element, the problem and, for an
    undeclared event, where it stands in the text."""

    element: str | None
    problem: str | None
    message: str
    position: int | None = None


class ConditionReport(BaseModel):
    """Whether a condition parses, the error naming the problem and, when it
    does, the events it reads and its normal form (the two are left out of
    an invalid condition's report)."""

    model_config = ConfigDict(extra="forbid")

    valid: bool
    error: ConditionError | None
    events: list[str] | None = None
    normalized: str | None = None


def validate_condition(condition: str, events: list[str] | None) -> ConditionReport:
    """Check one condition (and, when ``events`` is given, that it uses only those)."""
    try:
        expr = parse_condition(condition)
    except NetError as err:
        return ConditionReport(valid=False, error=ConditionError(**err.to_dict()))
    if events is not None:
        unknown = sorted(expr.events() - set(events))
        if unknown:
            return ConditionReport(
                valid=False,
                error=ConditionError(
                    element="condition",
                    problem=f"undeclared event(s) {', '.join(unknown)}",
                    message=f"condition uses undeclared event(s) {', '.join(unknown)}",
                    position=condition.find(unknown[0]),
                ),
            )
    return ConditionReport(
        valid=True, error=None, events=sorted(expr.events()), normalized=str(expr)
    )

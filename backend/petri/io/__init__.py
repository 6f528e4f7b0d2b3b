"""Reading and writing net files: the native JSON document and PNML."""

from __future__ import annotations

from pathlib import Path

from backend.petri.document import NetDocument, document_from_json, document_to_json
from backend.petri.errors import NetError

__all__ = ["load_net_file", "load_net_text", "save_net_file"]


def load_net_text(data: bytes | str, hint: str = "") -> NetDocument:
    """Parse a net from bytes: JSON when it looks like JSON, else PNML."""
    raw = data.encode() if isinstance(data, str) else data
    head = raw.lstrip()[:1]
    if head in (b"{", b"["):
        return document_from_json(raw)
    if head == b"<":
        from backend.petri.io.pnml import document_from_pnml

        return document_from_pnml(raw)
    raise NetError(hint or "file", "neither a JSON net document nor a PNML (XML) file")


def load_net_file(path: str | Path) -> NetDocument:
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise NetError(str(p), f"cannot read file: {err.strerror}") from None
    try:
        return load_net_text(raw, str(p))
    except NetError as err:
        if err.element and str(p) in err.element:
            raise
        raise NetError(f"{p.name}: {err.element}" if err.element else p.name, err.problem) from None


def save_net_file(doc: NetDocument, path: str | Path) -> None:
    """Write atomically (temp file + rename); PNML when the suffix says so."""
    p = Path(path)
    if p.suffix.lower() in (".pnml", ".xml"):
        from backend.petri.io.pnml import document_to_pnml

        text = document_to_pnml(doc)
    else:
        text = document_to_json(doc)
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(p)

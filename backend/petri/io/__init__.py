"""Reading and writing net files: the native JSON document and PNML."""

from __future__ import annotations

import codecs
from pathlib import Path

from backend.petri.document import NetDocument, document_from_json, document_to_json
from backend.petri.errors import NetError
from backend.petri.limits import check_size

__all__ = ["first_char", "load_net_file", "load_net_text", "save_net_file"]


# Byte-order marks, UTF-32 before UTF-16 (FF FE 00 00 starts with FF FE).
_BOMS = (
    (codecs.BOM_UTF8, "utf-8"),
    (codecs.BOM_UTF32_LE, "utf-32-le"),
    (codecs.BOM_UTF32_BE, "utf-32-be"),
    (codecs.BOM_UTF16_LE, "utf-16-le"),
    (codecs.BOM_UTF16_BE, "utf-16-be"),
)


def first_char(raw: bytes) -> str:
    """The first non-blank character of a file in any Unicode encoding.

    Sniffing the first raw byte mistook a byte-order mark (Windows editors
    write one) or UTF-16 for a file of neither kind. Without a mark, the
    zero bytes around an ASCII first character give the encoding, as in
    XML 1.0 Appendix F; JSON and XML parsers then read the bytes themselves.
    """
    for bom, enc in _BOMS:
        if raw.startswith(bom):
            return raw[len(bom) : len(bom) + 4096].decode(enc, "ignore").lstrip()[:1]
    z = [i < len(raw) and raw[i] == 0 for i in range(4)]
    enc = (
        "utf-32-be"
        if z[0] and z[1] and z[2]
        else "utf-32-le"
        if z[1] and z[2] and z[3]
        else "utf-16-be"
        if z[0]
        else "utf-16-le"
        if z[1]
        else "latin-1"  # UTF-8 and the 8-bit encodings agree on ASCII
    )
    return raw[:4096].decode(enc, "ignore").lstrip()[:1]


def load_net_text(data: bytes | str, hint: str = "") -> NetDocument:
    """Parse a net from bytes: JSON when it looks like JSON, else PNML."""
    raw = data.encode("utf-8", "surrogatepass") if isinstance(data, str) else data
    check_size(raw, hint or "file")
    head = first_char(raw)
    if head in ("{", "["):
        return document_from_json(raw)
    if head == "<":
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

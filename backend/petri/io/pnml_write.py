"""PNML export: standard ISO/IEC 15909-2 P/T nets plus the rtm block.

The file is plain PNML 2009 (namespace, net type ptnet, one page, names,
initial markings, inscriptions, node positions, arc waypoints, name offsets)
that any PNML reader accepts; what P/T PNML cannot express rides in the
``<toolspecific tool="rtm" version="1">`` block
(:mod:`backend.petri.io.pnml_payload`), so reading the file back with rtm
gives the very same :class:`NetDocument`.

Two things keep the standard part valid whatever the document holds: ids
that are not XML NCNames (PNML ids are ``xsd:ID``), or that clash between
arcs and nodes, are renamed in the file and mapped back by the block; names
that XML text cannot carry verbatim are written cleaned up and kept exactly
in the block.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from decimal import Decimal

from backend.petri.document import NetDocument
from backend.petri.io.pnml_payload import RTM_TOOL, RTM_TOOL_VERSION, PlaceExtra, RtmPayload
from backend.petri.layout import Point
from backend.petri.net import ArcKind, PlaceRole

__all__ = ["PNML_NAMESPACE", "PTNET_TYPE", "write_pnml"]

PNML_NAMESPACE = "http://www.pnml.org/version-2009/grammar/pnml"
PTNET_TYPE = "http://www.pnml.org/version-2009/grammar/ptnet"

# A conservative (ASCII) NCName: what every PNML reader takes as an id.
_NCNAME = re.compile(r"[A-Za-z_][A-Za-z0-9._-]*")
_NOT_NCNAME_CHAR = re.compile(r"[^A-Za-z0-9._-]")
# Characters XML 1.0 cannot hold (section 2.2), plus CR, which parsers turn into LF.
_NOT_XML_TEXT = re.compile("[^\t\n\x20-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]|\r")


def _survives_xml(text: str) -> bool:
    """True when writing ``text`` as element text and reading it back
    (the reader strips surrounding whitespace) gives ``text``."""
    return text == text.strip() and not _NOT_XML_TEXT.search(text)


def _xml_text(text: str) -> str:
    return _NOT_XML_TEXT.sub(" ", text).strip()


def _decimal(x: float) -> str:
    """A float as an xsd:decimal (no exponent) that reads back exactly."""
    s = format(Decimal(repr(float(x))), "f")
    return s[:-2] if s.endswith(".0") else s


class _Ids:
    """Allocates unique NCName ids for the file, preferring the rtm id."""

    def __init__(self) -> None:
        self.used: set[str] = set()
        self.renamed: dict[str, str] = {}

    def take(self, rtm_id: str) -> str:
        if _NCNAME.fullmatch(rtm_id) and rtm_id not in self.used:
            self.used.add(rtm_id)
            return rtm_id
        base = _NOT_NCNAME_CHAR.sub("_", rtm_id)
        if not _NCNAME.fullmatch(base):
            base = "_" + base
        cand, k = base, 2
        while cand in self.used:
            cand, k = f"{base}-{k}", k + 1
        self.used.add(cand)
        self.renamed[cand] = rtm_id
        return cand

    def fresh(self, base: str) -> str:
        before = dict(self.renamed)
        cand = self.take(base)
        self.renamed = before  # net and page ids have no rtm counterpart
        return cand


def _sub(parent: ET.Element, tag: str, text: str | None = None, **attrib: str) -> ET.Element:
    e = ET.SubElement(parent, tag, attrib)
    if text is not None:
        e.text = text
    return e


def _position(parent: ET.Element, tag: str, p: Point) -> None:
    _sub(parent, tag, x=_decimal(p.x), y=_decimal(p.y))


def write_pnml(doc: NetDocument) -> str:
    """Serialise a document as PNML text (UTF-8 declaration, indented)."""
    ids = _Ids()
    net = doc.net
    layout = doc.layout
    file_id = {p.id: ids.take(p.id) for p in net.places}
    file_id.update({t.id: ids.take(t.id) for t in net.transitions})
    arc_file_id = {a.id: ids.take(a.id) for a in net.arcs}
    net_id = ids.fresh(_xml_text(doc.name) or "net")
    page_id = ids.fresh("page0")

    names: dict[str, str] = {}
    root = ET.Element("pnml", {"xmlns": PNML_NAMESPACE})
    e_net = _sub(root, "net", id=net_id, type=PTNET_TYPE)
    if _xml_text(doc.name):
        _sub(_sub(e_net, "name"), "text", _xml_text(doc.name))
    e_tool = _sub(e_net, "toolspecific", tool=RTM_TOOL, version=RTM_TOOL_VERSION)
    page = _sub(e_net, "page", id=page_id)

    nodes = [("place", p.id, p.name) for p in net.places]
    nodes += [("transition", t.id, t.name) for t in net.transitions]
    elements: dict[str, ET.Element] = {}
    for tag, ident, name in nodes:
        e = _sub(page, tag, id=file_id[ident])
        elements[ident] = e
        if not _survives_xml(name):
            names[ident] = name
        offset = layout.labels.get(ident)
        if name or offset is not None:
            e_name = _sub(e, "name")
            _sub(e_name, "text", _xml_text(name))
            if offset is not None:
                _position(_sub(e_name, "graphics"), "offset", offset)
        if ident in layout.nodes:
            _position(_sub(e, "graphics"), "position", layout.nodes[ident])
    for p in net.places:
        if p.initial_tokens:
            _sub(_sub(elements[p.id], "initialMarking"), "text", str(p.initial_tokens))
    for a in net.arcs:
        e = _sub(
            page, "arc", id=arc_file_id[a.id], source=file_id[a.source], target=file_id[a.target]
        )
        _sub(_sub(e, "inscription"), "text", str(a.weight))
        path = layout.arcs.get(a.id)
        if path:
            graphics = _sub(e, "graphics")
            for point in path:
                _position(graphics, "position", point)

    payload = RtmPayload(
        name=doc.name,
        description=doc.description,
        ids=ids.renamed,
        names=names,
        places={
            p.id: PlaceExtra(role=p.role, capacity=p.capacity)
            for p in net.places
            if p.role is not PlaceRole.RESOURCE or p.capacity is not None
        },
        inhibitor_arcs=tuple(a.id for a in net.arcs if a.kind is ArcKind.INHIBITOR),
        empty_arc_paths=tuple(a for a, path in layout.arcs.items() if not path),
        labels=layout.labels,
        folds={k: tuple(v) for k, v in layout.folds.items()},
        interpretation=doc.interpretation,
        timing=doc.timing,
    )
    e_tool.text = payload.to_text()
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"

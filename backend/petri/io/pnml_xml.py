"""Safe XML parsing for PNML: a small element tree with line numbers.

The tree is built with the stdlib expat parser directly (not ElementTree) for
two reasons: every element keeps the line it starts on, so an import error can
say *where* the bad element is; and expat's handlers let us refuse a document
type declaration (and with it every entity declaration) the moment it
appears, whatever the file's encoding, so "billion laughs" and external
entity files never expand. PNML needs neither DTDs nor entities.
"""

from __future__ import annotations

from xml.parsers import expat

from backend.petri.errors import NetError
from backend.petri.limits import MAX_DEPTH

__all__ = ["XmlNode", "parse_xml"]


class XmlNode:
    """One XML element: local tag name (namespace dropped), attributes,
    children in document order, concatenated character data and the line it
    starts on (1-based)."""

    __slots__ = ("attrib", "children", "line", "namespace", "tag", "text")

    def __init__(self, tag: str, namespace: str, attrib: dict[str, str], line: int) -> None:
        self.tag = tag
        self.namespace = namespace
        self.attrib = attrib
        self.line = line
        self.children: list[XmlNode] = []
        self.text = ""

    def child(self, tag: str) -> XmlNode | None:
        """First direct child with this local tag name, or None."""
        for c in self.children:
            if c.tag == tag:
                return c
        return None

    def __repr__(self) -> str:
        return f"<{self.tag} line {self.line}>"


class _Refused(Exception):
    def __init__(self, line: int, what: str) -> None:
        self.line = line
        self.what = what


def parse_xml(data: bytes | str) -> XmlNode:
    """Parse an XML document into an :class:`XmlNode` tree.

    Args:
        data: the raw file (bytes: the encoding declaration is honoured) or
            text (the declaration is ignored, the text is already decoded).

    Returns:
        The root element.

    Raises:
        NetError: on malformed XML (with line and column) or when the file has
            a DOCTYPE or ENTITY declaration.
    """
    # Namespaced names arrive as "uri}local"; un-namespaced ones as "local".
    parser = expat.ParserCreate(namespace_separator="}")
    parser.buffer_text = True
    parser.buffer_size = 1 << 16
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)

    stack: list[XmlNode] = []
    root: list[XmlNode] = []
    split_cache: dict[str, tuple[str, str]] = {}

    def start(name: str, attrs: dict[str, str]) -> None:
        parts = split_cache.get(name)
        if parts is None:
            ns, _, local = name.rpartition("}")
            parts = split_cache[name] = (local, ns)
        if len(stack) >= MAX_DEPTH:
            # checked as the file streams in: the tree is never built deeper
            raise NetError(
                "document",
                f"line {parser.CurrentLineNumber}: elements nested more than {MAX_DEPTH} "
                "levels deep",
            )
        node = XmlNode(parts[0], parts[1], attrs, parser.CurrentLineNumber)
        if stack:
            stack[-1].children.append(node)
        else:
            root.append(node)
        stack.append(node)

    def end(_name: str) -> None:
        stack.pop()

    def chars(data: str) -> None:
        # With buffer_text, an element's text arrives in one piece unless it
        # is interrupted by a child or exceeds the buffer: += stays cheap.
        if stack:
            stack[-1].text += data

    def doctype(name: str, *_args: object) -> None:
        raise _Refused(parser.CurrentLineNumber, f"a DOCTYPE declaration (<!DOCTYPE {name}>)")

    def entity(name: str, *_args: object) -> None:
        raise _Refused(parser.CurrentLineNumber, f"an ENTITY declaration ({name})")

    def external(*_args: object) -> int:
        raise _Refused(parser.CurrentLineNumber, "an external entity reference")

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.CharacterDataHandler = chars
    parser.StartDoctypeDeclHandler = doctype
    parser.EntityDeclHandler = entity
    parser.ExternalEntityRefHandler = external
    try:
        parser.Parse(data, True)
    except _Refused as err:
        raise NetError(
            "document",
            f"line {err.line}: the file contains {err.what}; PNML needs no DTD or "
            "entities and rtm refuses them (they can expand without bound)",
        ) from None
    except expat.ExpatError as err:
        raise NetError(
            "document",
            f"invalid XML at line {err.lineno} column {err.offset + 1}: "
            f"{expat.ErrorString(err.code)}",
        ) from None
    if not root:  # pragma: no cover - expat reports "no element found" first
        raise NetError("document", "the file holds no XML element")
    return root[0]

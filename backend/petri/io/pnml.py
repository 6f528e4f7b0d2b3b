"""PNML import and export (ISO/IEC 15909-2 P/T nets; PIPE and WoPeD dialects).

Reading: :mod:`backend.petri.io.pnml_read` (dialects, references, merging of
duplicate arcs, errors). Writing: :mod:`backend.petri.io.pnml_write`. What
standard PNML cannot carry travels in the rtm toolspecific block
(:mod:`backend.petri.io.pnml_payload`), so that
``document_from_pnml(document_to_pnml(doc)) == doc``. XML parsing refuses DTDs
and entities (:mod:`backend.petri.io.pnml_xml`). See docs/pnml.md.
"""

from __future__ import annotations

from backend.petri.document import NetDocument
from backend.petri.io.pnml_payload import RTM_TOOL, RTM_TOOL_VERSION
from backend.petri.io.pnml_read import read_pnml
from backend.petri.io.pnml_write import PNML_NAMESPACE, PTNET_TYPE, write_pnml

__all__ = [
    "PNML_NAMESPACE",
    "PTNET_TYPE",
    "RTM_TOOL",
    "RTM_TOOL_VERSION",
    "document_from_pnml",
    "document_to_pnml",
]


def document_from_pnml(data: bytes | str) -> NetDocument:
    """Read a PNML file (standard P/T, PIPE or WoPeD flavour) as a document.

    Args:
        data: the file's bytes (its encoding declaration is honoured) or text.

    Returns:
        The validated :class:`NetDocument`.

    Raises:
        NetError: naming the element and the problem, e.g.
            ``arc a12: target 'p9' does not exist (line 40)``.

    >>> doc = document_from_pnml(
    ...     '<pnml><net id="n"><place id="p"><initialMarking><text>2</text>'
    ...     '</initialMarking></place></net></pnml>')
    >>> doc.name, doc.net.places[0].initial_tokens
    ('n', 2)
    """
    return read_pnml(data)


def document_to_pnml(doc: NetDocument) -> str:
    """Write a document as standard PNML 2009 P/T net text with an rtm block.

    >>> from backend.petri.document import NetDocument
    >>> document_from_pnml(document_to_pnml(NetDocument(name="x"))) == NetDocument(name="x")
    True
    """
    return write_pnml(doc)

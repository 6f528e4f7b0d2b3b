"""PNML import: ISO/IEC 15909-2 P/T nets and the PIPE and WoPeD dialects.

One reader serves every dialect, because they differ in details that never
conflict:

- namespace: the PNML 2009 grammar namespace, or none (PIPE, WoPeD); element
  names are matched on their local part;
- label text: ``<text>`` (standard) or ``<value>`` (PIPE);
- token counts: ``N`` or PIPE's token-class lists ``Default,N[,Class,M...]``;
  a non-zero count of a class other than ``Default`` is coloured and refused;
- pages: nested ``<page>`` elements are flattened; ``referencePlace`` and
  ``referenceTransition`` nodes are resolved to the node they stand for;
- PIPE extras: ``<capacity>`` (0 = unlimited), arc ``<type value=...>``
  (normal or inhibitor), transition ``<rate>``, ``<timed>``, ``<priority>``,
  ``<infiniteServer>`` (mapped to GSPN timing, see :func:`_pipe_timing`),
  ``<arcpath>`` points (the first and last are the arc's end points and are
  dropped; the rest are waypoints), ``<definition>`` of named rates;
- toolspecific blocks of other tools (NUPN, WoPeD) are ignored; the rtm block
  (:mod:`backend.petri.io.pnml_payload`) restores what standard PNML cannot
  carry.

Duplicate arcs (same source, target and kind, after references are resolved)
are merged into one arc whose weight is the sum of their weights, keeping the
id and waypoints of the first: firing-rule-wise a transition consuming w1 and
w2 tokens through two arcs from p consumes w1 + w2 (Murata 1989, section II).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Literal, Required, TypedDict

from backend.petri.document import NetDocument, document_from_dict
from backend.petri.errors import NetError
from backend.petri.interpretation import Interpretation
from backend.petri.io.pnml_payload import RTM_TOOL, PlaceExtra, RtmPayload, parse_payload
from backend.petri.io.pnml_xml import XmlNode, parse_xml
from backend.petri.limits import bounded_int
from backend.petri.timing import Timing

__all__ = ["read_pnml"]

_NODE_TAGS = ("place", "transition")
_REF_TAGS = {"referencePlace": "place", "referenceTransition": "transition"}
# High-level net types whose inscriptions are terms, not numbers.
_REFUSED_TYPES = ("symmetricnet", "highlevelnet", "pt-hlpng", "hlpn")
_INT = re.compile(r"\+?[0-9]+")
_NEG_INT = re.compile(r"-[0-9]+")
_MAX_ID = 400
_DEFAULT_CLASS = "Default"
_DEFAULT_EXTRA = PlaceExtra()


# What the reader gathers, key for key the JSON document that
# document_from_dict then validates (so its errors name the elements).
class _NodeDraft(TypedDict, total=False):
    """A place or a transition."""

    id: Required[str]
    name: Required[str]
    initial_tokens: int
    capacity: int | None
    role: str


class _ArcDraft(TypedDict):
    id: str
    source: str
    target: str
    weight: int
    kind: str


class _NetDraft(TypedDict):
    places: list[_NodeDraft]
    transitions: list[_NodeDraft]
    arcs: list[_ArcDraft]


class _TransitionTimingDraft(TypedDict, total=False):
    """PIPE's timing of one transition (see :meth:`_NetReader._pipe_timing`)."""

    kind: Required[Literal["timed", "immediate"]]
    rate_per_s: float | None
    server: Literal["single", "infinite"]
    weight: float | None
    priority: Required[int]


class _TimingDraft(TypedDict):
    transitions: dict[str, _TransitionTimingDraft]


class _PointDraft(TypedDict):
    x: float
    y: float


class _LayoutDraft(TypedDict, total=False):
    nodes: Required[dict[str, _PointDraft]]
    arcs: Required[dict[str, list[_PointDraft]]]
    labels: Required[dict[str, _PointDraft]]
    folds: dict[str, list[str]]


class _DocumentDraft(TypedDict, total=False):
    name: Required[str]
    description: str
    net: Required[_NetDraft]
    interpretation: Interpretation
    timing: Required[_TimingDraft | Timing]
    layout: Required[_LayoutDraft]


def read_pnml(data: bytes | str) -> NetDocument:
    """Parse a PNML file into a :class:`NetDocument`.

    Args:
        data: the file's bytes (encoding declaration honoured) or text.

    Returns:
        The validated document.

    Raises:
        NetError: naming the element and the problem for any malformed,
            unsupported or inconsistent input.
    """
    root = parse_xml(data)
    if root.tag != "pnml":
        raise NetError("document", f"the root element is <{root.tag}>, not <pnml>")
    nets = [c for c in root.children if c.tag == "net"]
    if not nets:
        raise NetError("pnml", "no <net> element")
    if len(nets) > 1:
        raise NetError(
            "pnml", f"the file holds {len(nets)} <net> elements; rtm reads one net per file"
        )
    return _NetReader(nets[0]).document()


def _where(kind: str, node: XmlNode) -> str:
    ident = node.attrib.get("id")
    return f"{kind} {ident}" if ident else f"{kind} at line {node.line}"


def _label_text(node: XmlNode | None) -> str | None:
    """Text of a PNML label: ``<text>`` (standard) or ``<value>`` (PIPE)."""
    if node is None:
        return None
    for c in node.children:
        if c.tag in ("text", "value"):
            return c.text
    return None


def _number(value: str | None, where: str, what: str) -> float:
    try:
        x = float(value) if value is not None else math.nan
    except ValueError:
        x = math.nan
    if not math.isfinite(x):
        raise NetError(where, f"{what} {value!r} is not a finite number")
    return x


def _woped_to_centre(
    graphics: XmlNode,
    ident: str,
    where: str,
    positions: dict[str, tuple[float, float]],
    offsets: dict[str, tuple[float, float]],
) -> None:
    """WoPeD writes a node's top-left corner beside its ``<dimension>`` and
    its name's ``<offset>`` as an absolute page position; rtm (like ISO/IEC
    15909-2) keeps the node's centre and the label relative to it."""
    x, y = positions[ident]
    dim = graphics.child("dimension")
    if dim is not None:
        w, h = _point(dim, where, "dimension")
        x, y = x + w / 2, y + h / 2
        positions[ident] = (x, y)
    if ident in offsets:
        ox, oy = offsets[ident]
        offsets[ident] = (ox - x, oy - y)


def _point(node: XmlNode, where: str, what: str) -> tuple[float, float]:
    return (
        _number(node.attrib.get("x"), where, f"{what} x"),
        _number(node.attrib.get("y"), where, f"{what} y"),
    )


def _count(text: str, where: str, what: str, line: int) -> int:
    """A token count: ``N`` or a PIPE token-class list ``Class,N,...``.

    Only the ``Default`` class is P/T; a positive count of any other class
    is a coloured net, which rtm does not support.
    """
    s = text.strip()
    if "," not in s:
        if _INT.fullmatch(s):
            return bounded_int(s, f"{where}: {what} (line {line})")
        if _NEG_INT.fullmatch(s):
            raise NetError(where, f"{what} {s} is negative (line {line})")
        raise NetError(where, f"{what} {s!r} is not a non-negative integer (line {line})")
    parts = [p.strip() for p in s.split(",")]
    if len(parts) % 2:
        raise NetError(
            where, f"{what} {s!r} is not a list of token-class and count pairs (line {line})"
        )
    total = 0
    for cls, n_text in zip(parts[::2], parts[1::2], strict=True):
        n = _count(n_text, where, f"{what} count of class {cls!r}", line)
        if cls == _DEFAULT_CLASS:
            total += n
        elif n:
            raise NetError(
                where,
                f"coloured tokens are not supported: {what} {s!r} has {n} token(s) of class "
                f"{cls!r} (line {line}); rtm reads P/T nets, whose only class is 'Default'",
            )
    return total


@dataclass
class _Arc:
    id: str
    source: str
    target: str
    weight: int
    kind: str
    waypoints: list[tuple[float, float]] = field(default_factory=list)


class _NetReader:
    """Walks one ``<net>`` element once (linear in the file's size)."""

    def __init__(self, net: XmlNode) -> None:
        self.net = net
        self.nodes: list[tuple[str, XmlNode]] = []  # (kind, element) in file order
        self.refs: list[tuple[str, XmlNode]] = []
        self.arcs: list[XmlNode] = []
        self.definitions: dict[str, str] = {}
        self.payload_node: XmlNode | None = None
        self.net_name: str | None = None

    # -- collecting -------------------------------------------------------------

    def _check_type(self) -> None:
        net_type = self.net.attrib.get("type", "")
        if any(t in net_type.lower() for t in _REFUSED_TYPES):
            raise NetError(
                f"net {self.net.attrib.get('id', '')}".strip(),
                f"net type {net_type!r} is a high-level (coloured) net; rtm reads P/T nets",
            )

    def _written_by_woped(self) -> bool:
        """WoPeD marks its nodes with ``<toolspecific tool="WoPeD">``."""
        return any(
            c.tag == "toolspecific" and c.attrib.get("tool") == "WoPeD"
            for _, node in self.nodes
            for c in node.children
        )

    def _collect(self) -> None:
        net = self.net
        self.net_name = _label_text(net.child("name"))
        for c in net.children:
            if c.tag == "toolspecific" and c.attrib.get("tool") == RTM_TOOL:
                if self.payload_node is not None:
                    raise NetError(
                        f"toolspecific rtm (line {c.line})", "the net has two rtm blocks"
                    )
                self.payload_node = c
        # Pages nest to any depth: walk with an explicit stack, in file order.
        stack = [iter(net.children)]
        while stack:
            c = next(stack[-1], None)
            if c is None:
                stack.pop()
                continue
            tag = c.tag
            if tag == "page":
                stack.append(iter(c.children))
            elif tag in _NODE_TAGS:
                self.nodes.append((tag, c))
            elif tag == "arc":
                self.arcs.append(c)
            elif tag in _REF_TAGS:
                self.refs.append((tag, c))
            elif tag == "definition" and "name" in c.attrib:
                self.definitions[c.attrib["name"]] = c.attrib.get("expression", "")

    # -- ids --------------------------------------------------------------------

    def _ids(self, payload: RtmPayload | None) -> dict[str, str]:
        """Check every id (present, well formed, unique); PNML id -> rtm id."""
        rename = payload.ids if payload else {}
        seen: dict[str, tuple[str, int]] = {}
        elements = [*self.nodes, *self.refs, *(("arc", a) for a in self.arcs)]
        for kind, node in elements:
            ident = node.attrib.get("id")
            if not ident:
                raise NetError(_where(kind, node), "missing id attribute")
            if ident != ident.strip():
                raise NetError(
                    f"{kind} at line {node.line}", f"id {ident!r} has surrounding whitespace"
                )
            if len(ident) > _MAX_ID:
                raise NetError(
                    f"{kind} at line {node.line}", f"id longer than {_MAX_ID} characters"
                )
            if ident in seen:
                other, line = seen[ident]
                raise NetError(
                    f"{kind} {ident}",
                    f"duplicate id (line {node.line}; the {other} at line {line} has it too)",
                )
            seen[ident] = (kind, node.line)
        for pid in rename:
            if pid not in seen:
                raise NetError("toolspecific rtm", f"ids: no element has the PNML id {pid!r}")
        return {pid: rename.get(pid, pid) for pid in seen}

    def _resolve_refs(self) -> dict[str, tuple[str, str]]:
        """PNML id of every node and reference node -> (kind, id of the real node)."""
        target: dict[str, tuple[str, str]] = {
            n.attrib["id"]: (k, n.attrib["id"]) for k, n in self.nodes
        }
        pending = {n.attrib["id"]: (k, n) for k, n in self.refs}
        for ident, (tag, _node) in pending.items():
            chain = [ident]
            cur = ident
            while cur not in target:
                if cur not in pending:
                    raise NetError(f"{tag} {ident}", f"refers to {cur!r}, which does not exist")
                ref = pending[cur][1].attrib.get("ref")
                if not ref:
                    raise NetError(f"{pending[cur][0]} {cur}", "missing ref attribute")
                if ref in chain:
                    raise NetError(
                        f"{tag} {ident}", "reference cycle: " + " -> ".join([*chain, ref])
                    )
                chain.append(ref)
                cur = ref
            kind, real = target[cur]
            for link in chain:
                want = _REF_TAGS[pending[link][0]] if link in pending else kind
                if want != kind:
                    raise NetError(
                        f"{pending[link][0]} {link}", f"refers to the {kind} {real!r}, not a {want}"
                    )
                target[link] = (kind, real)
        return target

    # -- elements ---------------------------------------------------------------

    def _arc(self, node: XmlNode, nodes: dict[str, tuple[str, str]], rid: dict[str, str]) -> _Arc:
        ident = node.attrib["id"]
        where = f"arc {ident}"
        ends = []
        for end in ("source", "target"):
            ref = node.attrib.get(end)
            if not ref:
                raise NetError(where, f"missing {end} attribute (line {node.line})")
            if ref not in nodes:
                raise NetError(where, f"{end} {ref!r} does not exist (line {node.line})")
            ends.append(nodes[ref])
        (skind, src), (tkind, dst) = ends
        if skind == tkind:
            raise NetError(
                where,
                f"joins two {skind}s ({src!r} -> {dst!r}); an arc must join a place and a "
                f"transition (line {node.line})",
            )
        text = _label_text(node.child("inscription"))
        weight = 1 if text is None or not text.strip() else _count(text, where, "weight", node.line)
        if weight < 1:
            raise NetError(where, f"weight {weight} must be at least 1 (line {node.line})")
        kind = "normal"
        type_node = node.child("type")
        if type_node is not None:
            kind = (type_node.attrib.get("value") or _label_text(type_node) or "").strip()
            if kind not in ("normal", "inhibitor"):
                raise NetError(where, f"arc type {kind!r} is not supported (normal or inhibitor)")
            if kind == "inhibitor" and skind != "place":
                raise NetError(where, "an inhibitor arc must go from a place to a transition")
        waypoints: list[tuple[float, float]] = []
        graphics = node.child("graphics")
        if graphics is not None:
            waypoints = [
                _point(p, where, "waypoint") for p in graphics.children if p.tag == "position"
            ]
        if not waypoints:
            path = [_point(p, where, "arcpath point") for p in node.children if p.tag == "arcpath"]
            waypoints = path[1:-1]
        return _Arc(rid[ident], rid[src], rid[dst], weight, kind, waypoints)

    def _pipe_timing(self, node: XmlNode, where: str) -> _TransitionTimingDraft | None:
        """PIPE's transition tags as GSPN timing (Ajmone Marsan et al. 1995, ch. 2).

        timed=true: exponential with rate ``<rate>``, infinite server when
        ``<infiniteServer>`` is true. timed=false (PIPE's default):
        immediate, random-switch weight ``<rate>``, priority ``<priority>``.
        A timed transition's priority plays no part in a GSPN; a PIPE value
        below 1 there is read as 1.
        """
        tags = {c.tag: _label_text(c) for c in node.children if c.tag in _PIPE_TIMING_TAGS}
        if not tags:
            return None
        timed = _boolean(tags.get("timed"), where, "timed")
        infinite = _boolean(tags.get("infiniteServer"), where, "infiniteServer")
        rate: float | None = None
        if tags.get("rate") is not None and tags["rate"].strip():
            text = tags["rate"].strip()
            text = self.definitions.get(text, text)
            rate = _number(text, where, "rate")
            if rate <= 0:
                raise NetError(where, f"rate {rate} must be positive")
        priority = 1
        if tags.get("priority") is not None and tags["priority"].strip():
            text = tags["priority"].strip()
            if not (_INT.fullmatch(text) or _NEG_INT.fullmatch(text)):
                raise NetError(where, f"priority {text!r} is not an integer")
            priority = bounded_int(text, f"{where}: priority")
        if timed:
            return {
                "kind": "timed",
                "rate_per_s": rate,
                "server": "infinite" if infinite else "single",
                "priority": max(priority, 1),
            }
        if priority < 1:
            raise NetError(where, f"priority {priority} of an immediate transition must be >= 1")
        return {"kind": "immediate", "weight": rate, "priority": priority}

    # -- the document -----------------------------------------------------------

    def document(self) -> NetDocument:
        self._check_type()
        self._collect()
        payload = None
        if self.payload_node is not None:
            p = self.payload_node
            payload = parse_payload(p.text, p.attrib.get("version"), p.line)
        rid = self._ids(payload)
        nodes = self._resolve_refs()

        woped = self._written_by_woped()
        places: list[_NodeDraft] = []
        transitions: list[_NodeDraft] = []
        positions: dict[str, tuple[float, float]] = {}
        offsets: dict[str, tuple[float, float]] = {}
        timing: dict[str, _TransitionTimingDraft] = {}
        for kind, node in self.nodes:
            pid = node.attrib["id"]
            ident = rid[pid]
            where = f"{kind} {pid}"
            name_node = node.child("name")
            element: _NodeDraft = {"id": ident, "name": (_label_text(name_node) or "").strip()}
            graphics = node.child("graphics")
            pos = graphics.child("position") if graphics is not None else None
            if pos is not None:
                positions[ident] = _point(pos, where, "position")
            label_graphics = name_node.child("graphics") if name_node is not None else None
            offset = label_graphics.child("offset") if label_graphics is not None else None
            if offset is not None:
                offsets[ident] = _point(offset, where, "name offset")
            if woped and pos is not None:
                _woped_to_centre(graphics, ident, where, positions, offsets)
            if kind == "place":
                text = _label_text(node.child("initialMarking"))
                element["initial_tokens"] = (
                    _count(text, where, "initial marking", node.line)
                    if text is not None and text.strip()
                    else 0
                )
                cap = _label_text(node.child("capacity"))
                if cap is not None and cap.strip():
                    n = _count(cap, where, "capacity", node.line)
                    element["capacity"] = n or None  # PIPE: 0 means unlimited
                places.append(element)
            else:
                t = self._pipe_timing(node, where)
                if t is not None:
                    timing[ident] = t
                transitions.append(element)

        arcs: list[_Arc] = []
        by_key: dict[tuple[str, str, str], _Arc] = {}
        inhibitors = set(payload.inhibitor_arcs) if payload else set()
        for node in self.arcs:
            arc = self._arc(node, nodes, rid)
            if payload is not None:
                arc.kind = "inhibitor" if arc.id in inhibitors else "normal"
            key = (arc.source, arc.target, arc.kind)
            first = by_key.get(key)
            if first is None:
                by_key[key] = arc
                arcs.append(arc)
            else:
                first.weight += arc.weight

        doc: _DocumentDraft = {
            "name": (self.net_name or "").strip() or self.net.attrib.get("id", ""),
            "net": {
                "places": places,
                "transitions": transitions,
                "arcs": [
                    {
                        "id": a.id,
                        "source": a.source,
                        "target": a.target,
                        "weight": a.weight,
                        "kind": a.kind,
                    }
                    for a in arcs
                ],
            },
            "timing": {"transitions": timing},
            "layout": {
                "nodes": {k: {"x": x, "y": y} for k, (x, y) in positions.items()},
                "arcs": {
                    a.id: [{"x": x, "y": y} for x, y in a.waypoints] for a in arcs if a.waypoints
                },
                "labels": {k: {"x": x, "y": y} for k, (x, y) in offsets.items()},
            },
        }
        if payload is not None:
            _apply_payload(doc, payload, {a.id for a in arcs})
        return document_from_dict(doc)


_PIPE_TIMING_TAGS = frozenset({"rate", "timed", "priority", "infiniteServer"})


def _boolean(text: str | None, where: str, what: str) -> bool:
    if text is None or not text.strip():
        return False
    s = text.strip().lower()
    if s not in ("true", "false"):
        raise NetError(where, f"{what} {text.strip()!r} is not true or false")
    return s == "true"


def _apply_payload(doc: _DocumentDraft, payload: RtmPayload, arc_ids: set[str]) -> None:
    """Overlay the rtm block: it is authoritative for everything it carries."""
    net = doc["net"]
    places = {p["id"]: p for p in net["places"]}
    elements = {**places, **{t["id"]: t for t in net["transitions"]}}
    doc["name"] = payload.name
    doc["description"] = payload.description
    for ident, name in payload.names.items():
        if ident not in elements:
            raise NetError("toolspecific rtm", f"names: no place or transition {ident!r}")
        elements[ident]["name"] = name
    for ident in payload.places:
        if ident not in places:
            raise NetError("toolspecific rtm", f"places: no place {ident!r}")
    for ident, place in places.items():
        extra = payload.places.get(ident, _DEFAULT_EXTRA)
        place["role"] = extra.role.value
        place["capacity"] = extra.capacity
    for label, ids in (
        ("inhibitor_arcs", payload.inhibitor_arcs),
        ("empty_arc_paths", payload.empty_arc_paths),
    ):
        for ident in ids:
            if ident not in arc_ids:
                raise NetError("toolspecific rtm", f"{label}: no arc {ident!r}")
    for ident in payload.empty_arc_paths:
        doc["layout"]["arcs"].setdefault(ident, [])
    doc["layout"]["labels"] = {k: p.model_dump() for k, p in payload.labels.items()}
    if payload.folds:
        doc["layout"]["folds"] = {k: list(v) for k, v in payload.folds.items()}
    # Validated already: the document takes the models as they are.
    doc["interpretation"] = payload.interpretation
    doc["timing"] = payload.timing

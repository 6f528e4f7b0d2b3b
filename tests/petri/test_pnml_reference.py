"""Every net in ../shared/reference (MCC, PIPE, WoPeD) loads, or is refused as
coloured, and what loads matches an independent reading of the raw file.

The independent reading uses regular expressions over the file text (no XML
parser, no code shared with rtm): it counts places, transitions and arcs,
reads ids, names, token counts (PIPE token-class lists included), arc
weights and kinds, positions, PIPE capacities and timing tags.
"""

from __future__ import annotations

import html
import re
from collections import defaultdict
from pathlib import Path

import pytest

from backend.petri import NetError, ServerSemantics, TransitionKind
from backend.petri.io import load_net_file
from tests.conftest import REFERENCE

FOLDERS = {"mcc": "*.pnml", "pipe": "*.xml", "woped": "*.pnml"}


def _reference_files() -> list[Path]:
    if not REFERENCE.is_dir():
        return [REFERENCE / "MISSING"]
    return sorted(
        f for folder, pattern in FOLDERS.items() for f in (REFERENCE / folder).glob(pattern)
    )


def _require_reference() -> None:
    if not REFERENCE.is_dir():
        pytest.fail(f"reference nets not found: expected the folder {REFERENCE}")


FILES = _reference_files()
IDS = [f"{p.parent.name}/{p.name}" for p in FILES]

# -- the independent reading -------------------------------------------------------

_STRIP = re.compile(r"<!--.*?-->|<toolspecific\b.*?</toolspecific>|<toolspecific\b[^>]*/>", re.S)
_ATTR = re.compile(r'([\w:]+)\s*=\s*"([^"]*)"')


def _elements(text: str, tag: str) -> list[tuple[dict[str, str], str]]:
    pattern = re.compile(rf"<{tag}\b([^>]*?)(?:/>|>(.*?)</{tag}>)", re.S)
    return [
        ({k: html.unescape(v) for k, v in _ATTR.findall(attrs)}, body or "")
        for attrs, body in pattern.findall(text)
    ]


def _label(body: str, label: str) -> str | None:
    block = re.search(rf"<{label}\b[^>]*>(.*?)</{label}>", body, re.S)
    if block is None:
        return None
    inner = re.search(r"<(text|value)>(.*?)</\1>", block.group(1), re.S)
    return html.unescape(inner.group(2)) if inner else None


def _classes(value: str | None) -> dict[str, int]:
    """Token classes of a PIPE value ("Default,1,Red,2") or a plain count."""
    if value is None or not value.strip():
        return {}
    parts = value.strip().split(",")
    if len(parts) == 1:
        return {"Default": int(parts[0])}
    return {parts[i].strip(): int(parts[i + 1]) for i in range(0, len(parts), 2)}


def _raw(path: Path) -> dict:
    original = path.read_bytes().decode("utf-8", errors="replace")
    woped = 'tool="WoPeD"' in original
    text = _STRIP.sub("", original)
    places = _elements(text, "place")
    transitions = _elements(text, "transition")
    arcs = _elements(text, "arc")
    coloured = False
    tokens, capacity, names, positions = {}, {}, {}, {}
    for attrs, body in places:
        classes = _classes(_label(body, "initialMarking"))
        coloured |= any(n > 0 for c, n in classes.items() if c != "Default")
        tokens[attrs["id"]] = classes.get("Default", 0)
        cap = _label(body, "capacity")
        if cap is not None:
            capacity[attrs["id"]] = int(cap) or None
    for attrs, body in places + transitions:
        names[attrs["id"]] = (_label(body, "name") or "").strip()
        pos = re.search(r'<position\s+x="([^"]*)"\s+y="([^"]*)"', body)
        if pos:
            x, y = float(pos.group(1)), float(pos.group(2))
            # WoPeD writes the top-left corner beside a <dimension>: rtm keeps centres.
            dim = re.search(r'<dimension\s+x="([^"]*)"\s+y="([^"]*)"', body)
            if dim and woped:
                x, y = x + float(dim.group(1)) / 2, y + float(dim.group(2)) / 2
            positions[attrs["id"]] = (x, y)
    weights: dict[tuple[str, str, str], int] = defaultdict(int)
    for attrs, body in arcs:
        classes = _classes(_label(body, "inscription")) or {"Default": 1}
        coloured |= any(n > 0 for c, n in classes.items() if c != "Default")
        kind = re.search(r'<type\s+value="(\w+)"', body)
        key = (attrs["source"], attrs["target"], kind.group(1) if kind else "normal")
        weights[key] += classes.get("Default", 0)
    timing = {}
    for attrs, body in transitions:
        tags = {t: _label(body, t) for t in ("rate", "timed", "priority", "infiniteServer")}
        if any(v is not None for v in tags.values()):
            timing[attrs["id"]] = tags
    return {
        "places": [a["id"] for a, _ in places],
        "transitions": [a["id"] for a, _ in transitions],
        "coloured": coloured,
        "tokens": tokens,
        "capacity": capacity,
        "names": names,
        "positions": positions,
        "weights": dict(weights),
        "timing": timing,
    }


# -- the tests ---------------------------------------------------------------------


def test_the_reference_folders_hold_the_documented_nets() -> None:
    _require_reference()
    counts = {folder: len(list((REFERENCE / folder).glob(p))) for folder, p in FOLDERS.items()}
    assert counts == {"mcc": 35, "pipe": 14, "woped": 4}  # README.md of the folder


@pytest.mark.parametrize("path", FILES, ids=IDS)
def test_reference_net_loads_and_matches_an_independent_reading(path: Path) -> None:
    _require_reference()
    raw = _raw(path)
    if raw["coloured"]:
        with pytest.raises(NetError) as err:
            load_net_file(path)
        assert "coloured tokens are not supported" in str(err.value)
        assert err.value.element and path.name in err.value.element
        return
    doc = load_net_file(path)
    net = doc.net
    assert [p.id for p in net.places] == raw["places"]
    assert [t.id for t in net.transitions] == raw["transitions"]
    assert {p.id: p.initial_tokens for p in net.places} == raw["tokens"]
    assert sum(p.initial_tokens for p in net.places) == sum(raw["tokens"].values())
    assert {p.id: p.name for p in net.places} | {t.id: t.name for t in net.transitions} == raw[
        "names"
    ]
    # Duplicate arcs merge: one rtm arc per (source, target, kind), weights summed.
    assert {(a.source, a.target, a.kind.value): a.weight for a in net.arcs} == raw["weights"]
    assert {k: (p.x, p.y) for k, p in doc.layout.nodes.items()} == raw["positions"]
    for p in net.places:
        assert p.capacity == raw["capacity"].get(p.id)


@pytest.mark.parametrize(
    "path", [f for f in FILES if f.parent.name == "pipe"], ids=lambda p: p.name
)
def test_pipe_timing_tags_become_gspn_timing(path: Path) -> None:
    _require_reference()
    raw = _raw(path)
    if raw["coloured"]:
        return  # refused; checked above
    timing = load_net_file(path).timing.transitions
    assert set(timing) == set(raw["timing"])
    for t, tags in raw["timing"].items():
        got = timing[t]
        rate = float(tags["rate"]) if tags["rate"] else None
        if (tags["timed"] or "").strip() == "true":
            assert got.kind is TransitionKind.TIMED
            assert got.rate_per_s == rate
            infinite = (tags["infiniteServer"] or "").strip() == "true"
            assert got.server is (ServerSemantics.INFINITE if infinite else ServerSemantics.SINGLE)
        else:
            assert got.kind is TransitionKind.IMMEDIATE
            assert got.weight == rate
            assert got.priority == int(tags["priority"] or 1)


def test_woped_positions_are_corners_and_name_offsets_are_absolute() -> None:
    """WoPeD writes a node's top-left corner with its <dimension>, and the
    name's <offset> as an absolute page position (unlike ISO 15909-2, where
    the offset is relative to the node). Read back from the XML with the
    standard library: the centre is corner + dimension / 2 and the label sits
    where WoPeD drew it."""
    import xml.etree.ElementTree as ET

    from backend.petri.io import load_net_file

    _require_reference()
    path = REFERENCE / "woped" / "MailboxUnbounded.pnml"
    doc = load_net_file(path)
    checked = 0
    for node in ET.parse(path).getroot().iter():
        if node.tag not in ("place", "transition"):
            continue
        pos = node.find("graphics/position")
        dim = node.find("graphics/dimension")
        off = node.find("name/graphics/offset")
        cx = float(pos.get("x")) + float(dim.get("x")) / 2
        cy = float(pos.get("y")) + float(dim.get("y")) / 2
        centre = doc.layout.nodes[node.get("id")]
        assert (centre.x, centre.y) == (cx, cy), node.get("id")
        label = doc.layout.labels[node.get("id")]
        assert (centre.x + label.x, centre.y + label.y) == (
            float(off.get("x")),
            float(off.get("y")),
        ), node.get("id")
        checked += 1
    assert checked == len(doc.net.places) + len(doc.net.transitions) > 0

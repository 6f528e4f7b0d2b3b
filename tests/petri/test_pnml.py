"""rtm -> PNML -> rtm is the identity, and the exported file is standard PNML.

The identity is checked by equality of NetDocuments on every example net, on
every reference net after one import, and on hypothesis-generated documents
(ids and names with spaces, XML-special and control characters, clashing arc
and node ids, every place role, inhibitor arcs, capacities, interpretation,
timing and layout). The exported text is checked by an independent minimal
reader written here with ElementTree against the PNML 2009 ptnet grammar.
"""

from __future__ import annotations

import doctest
import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import backend.petri.io.pnml as pnml_module
from backend.petri import (
    Arc,
    ArcKind,
    Interpretation,
    Layout,
    NetDocument,
    NetError,
    PetriNet,
    Place,
    PlaceRole,
    PlaceTiming,
    Point,
    PrimitiveAction,
    PrimitiveTask,
    ProblemElementTrial,
    ServerSemantics,
    Timing,
    Transition,
    TransitionKind,
    TransitionTiming,
)
from backend.petri.io import load_net_file, save_net_file
from backend.petri.io.pnml import document_from_pnml, document_to_pnml
from tests.conftest import REFERENCE

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "nets" / "examples"

NS = "{http://www.pnml.org/version-2009/grammar/pnml}"
PTNET = "http://www.pnml.org/version-2009/grammar/ptnet"
NCNAME = re.compile(r"[A-Za-z_][A-Za-z0-9._-]*")
DECIMAL = re.compile(r"[+-]?([0-9]+(\.[0-9]*)?|\.[0-9]+)")
CHILDREN = {
    "place": {"name", "graphics", "initialMarking", "toolspecific"},
    "transition": {"name", "graphics", "toolspecific"},
    "arc": {"name", "graphics", "inscription", "toolspecific"},
}


# -- an independent minimal ptnet reader ---------------------------------------------


def _local(e: ET.Element) -> str:
    assert e.tag.startswith(NS), f"element {e.tag} is outside the PNML namespace"
    return e.tag[len(NS) :]


def _decimal_point(e: ET.Element, tag: str) -> tuple[float, float]:
    assert _local(e) == tag and set(e.attrib) == {"x", "y"}
    assert DECIMAL.fullmatch(e.get("x", "")) and DECIMAL.fullmatch(e.get("y", ""))
    return float(e.get("x", "")), float(e.get("y", ""))


def _label_text(label: ET.Element, *, allow_graphics: bool) -> str:
    kids = [_local(c) for c in label]
    assert kids.count("text") == 1 and set(kids) <= {"text", "graphics", "toolspecific"}
    assert allow_graphics or "graphics" not in kids
    return label.findtext(NS + "text") or ""


def read_ptnet(text: str) -> dict[str, Any]:
    """Check the PNML 2009 ptnet grammar (one page) and return what it says."""
    root = ET.fromstring(text.encode("utf-8"))
    assert _local(root) == "pnml" and len(root) == 1
    net = root[0]
    assert _local(net) == "net" and net.get("type") == PTNET
    kinds = [_local(c) for c in net]
    assert set(kinds) <= {"name", "toolspecific", "page"} and kinds.count("page") == 1
    assert kinds.count("name") <= 1
    for tool in net.findall(NS + "toolspecific"):
        assert tool.get("tool") and tool.get("version")
    page = net.find(NS + "page")
    assert page is not None
    ids = [net.get("id"), page.get("id")]
    out: dict[str, Any] = {
        "places": {},
        "transitions": set(),
        "names": {},
        "arcs": {},
        "positions": {},
        "offsets": {},
        "paths": {},
        "payload": json.loads(net.findtext(NS + "toolspecific") or "{}"),
    }
    kind_of: dict[str, str] = {}
    for e in page:
        tag = _local(e)
        assert tag in CHILDREN and {_local(c) for c in e} <= CHILDREN[tag]
        ident = e.get("id", "")
        ids.append(ident)
        name = e.find(NS + "name")
        if name is not None:
            out["names"][ident] = _label_text(name, allow_graphics=True)
            graphics = name.find(NS + "graphics")
            if graphics is not None:
                (offset,) = list(graphics)
                out["offsets"][ident] = _decimal_point(offset, "offset")
        graphics = e.find(NS + "graphics")
        if tag == "arc":
            inscription = e.find(NS + "inscription")
            weight = 1 if inscription is None else _label_text(inscription, allow_graphics=True)
            assert re.fullmatch(r"[1-9][0-9]*", str(weight))
            out["arcs"][ident] = (e.get("source"), e.get("target"), int(weight))
            if graphics is not None:
                out["paths"][ident] = [_decimal_point(p, "position") for p in graphics]
            continue
        kind_of[ident] = tag
        if graphics is not None:
            (position,) = list(graphics)
            out["positions"][ident] = _decimal_point(position, "position")
        if tag == "place":
            marking = e.find(NS + "initialMarking")
            tokens = "0" if marking is None else _label_text(marking, allow_graphics=True)
            assert re.fullmatch(r"[0-9]+", tokens)
            out["places"][ident] = int(tokens)
        else:
            out["transitions"].add(ident)
    assert all(i and NCNAME.fullmatch(i) for i in ids), ids
    assert len(ids) == len(set(ids)), "ids must be unique in the file (xsd:ID)"
    for source, target, _ in out["arcs"].values():
        assert {kind_of[source], kind_of[target]} == {"place", "transition"}
    return out


def assert_standard_view_matches(doc: NetDocument, text: str) -> None:
    """What a plain ptnet reader sees agrees with the document."""
    seen = read_ptnet(text)
    rtm = {**{k: k for k in seen["names"]}, **seen["payload"].get("ids", {})}

    def back(pid: str) -> str:
        return seen["payload"].get("ids", {}).get(pid, pid)

    assert {back(p): n for p, n in seen["places"].items()} == {
        p.id: p.initial_tokens for p in doc.net.places
    }
    assert {back(t) for t in seen["transitions"]} == set(doc.net.transition_ids)
    assert {back(a): (back(s), back(t), w) for a, (s, t, w) in seen["arcs"].items()} == {
        a.id: (a.source, a.target, a.weight) for a in doc.net.arcs
    }
    exact = seen["payload"].get("names", {})
    for node in (*doc.net.places, *doc.net.transitions):
        file_name = next((n for p, n in seen["names"].items() if rtm.get(p, p) == node.id), "")
        if node.id not in exact:
            assert file_name == node.name
    assert {back(n): p for n, p in seen["positions"].items()} == {
        n: (p.x, p.y) for n, p in doc.layout.nodes.items()
    }
    assert {back(a): p for a, p in seen["paths"].items()} == {
        a: [(p.x, p.y) for p in path] for a, path in doc.layout.arcs.items() if path
    }


# -- round trips ---------------------------------------------------------------------


def _round_trip(doc: NetDocument) -> NetDocument:
    text = document_to_pnml(doc)
    assert_standard_view_matches(doc, text)
    return document_from_pnml(text)


def test_example_nets_round_trip() -> None:
    examples = sorted(EXAMPLES.glob("*.json"))
    assert examples, f"no example nets in {EXAMPLES}"
    for path in examples:
        doc = load_net_file(path)
        assert _round_trip(doc) == doc, path.name


def test_reference_nets_round_trip_after_one_import() -> None:
    if not REFERENCE.is_dir():
        pytest.fail(f"reference nets not found: expected the folder {REFERENCE}")
    loaded = 0
    for path in sorted(REFERENCE.glob("*/*")):
        if path.suffix not in (".pnml", ".xml"):
            continue
        try:
            doc = load_net_file(path)
        except NetError as err:
            assert "coloured tokens are not supported" in str(err)
            continue
        loaded += 1
        assert _round_trip(doc) == doc, path.name
    assert loaded >= 50


def test_save_net_file_writes_pnml_that_loads_back(tmp_path: Path) -> None:
    doc = load_net_file(sorted(EXAMPLES.glob("*.json"))[0])
    target = tmp_path / "net.pnml"
    save_net_file(doc, target)
    assert target.read_text(encoding="utf-8").startswith('<?xml version="1.0" encoding="UTF-8"?>')
    assert load_net_file(target) == doc


def test_docstring_examples() -> None:
    result = doctest.testmod(pnml_module)
    assert result.attempted >= 2 and result.failed == 0


# -- generated documents -------------------------------------------------------------

_ID_CHARS = st.sampled_from(list("abP01_ -.:/é中&<>\"'\x00\x7f\t\U0001f916"))
IDS = st.from_regex(r"[a-z][a-z0-9_]{0,3}", fullmatch=True) | st.text(
    _ID_CHARS, min_size=1, max_size=6
).filter(lambda s: re.fullmatch(r"\S(.*\S)?", s))
NAMES = st.text(max_size=8)  # any Unicode but surrogates: \r, \x00, spaces, ...
EVENTS = st.from_regex(r"[a-z][a-z0-9_]{0,4}", fullmatch=True).filter(
    lambda s: s not in {"and", "or", "not", "true", "false"}
)
COORD = st.floats(allow_nan=False, allow_infinity=False, width=64)
POINTS = st.builds(Point, x=COORD, y=COORD)
RATES = st.floats(min_value=1e-9, max_value=1e9, allow_nan=False)


@st.composite
def documents(draw: st.DrawFn) -> NetDocument:
    n_places = draw(st.integers(1, 5))
    n_transitions = draw(st.integers(0, 4))
    node_ids = draw(
        st.lists(
            IDS, min_size=n_places + n_transitions, max_size=n_places + n_transitions, unique=True
        )
    )
    pids, tids = node_ids[:n_places], node_ids[n_places:]
    places = []
    for pid in pids:
        capacity = draw(st.none() | st.integers(1, 6))
        places.append(
            Place(
                id=pid,
                name=draw(NAMES),
                initial_tokens=draw(st.integers(0, capacity or 30)),
                capacity=capacity,
                role=draw(st.sampled_from(PlaceRole)),
            )
        )
    transitions = [Transition(id=t, name=draw(NAMES)) for t in tids]
    candidates = [(p, t, k) for p in pids for t in tids for k in ArcKind]
    candidates += [(t, p, ArcKind.NORMAL) for p in pids for t in tids]
    chosen = (
        draw(st.lists(st.sampled_from(candidates), unique=True, max_size=8)) if candidates else []
    )
    # Arc ids may repeat node ids: allowed in rtm, not in a PNML file.
    arc_ids = draw(
        st.lists(
            IDS | st.sampled_from(node_ids), min_size=len(chosen), max_size=len(chosen), unique=True
        )
    )
    arcs = [
        Arc(id=i, source=s, target=t, weight=draw(st.integers(1, 5)), kind=k)
        for i, (s, t, k) in zip(arc_ids, chosen, strict=True)
    ]
    net = PetriNet(places=tuple(places), transitions=tuple(transitions), arcs=tuple(arcs))

    events = draw(st.lists(EVENTS, unique=True, max_size=3))
    tasks = []
    for p in places:
        if p.role is not PlaceRole.PRIMITIVE_TASK or not draw(st.booleans()):
            continue
        outputs = list(net.output_transitions(p.id))
        action = PrimitiveAction(
            name=draw(IDS),
            cost=draw(st.floats(0, 100)),
            reliability=draw(st.floats(0, 1)),
            mean_duration_s=draw(st.none() | st.floats(0.01, 100)),
            location=draw(st.none() | NAMES),
            parameters=draw(
                st.dictionaries(NAMES, st.integers() | NAMES | st.booleans(), max_size=2)
            ),
            trials=tuple(
                draw(
                    st.lists(
                        st.builds(
                            ProblemElementTrial,
                            element=st.text(min_size=1, max_size=4),
                            reliability=st.floats(0, 1),
                            cost=st.floats(0, 10),
                        ),
                        max_size=2,
                    )
                )
            ),
        )
        tasks.append(
            PrimitiveTask(
                place=p.id,
                actions=(action,),
                success_transitions=tuple(draw(st.lists(st.sampled_from(outputs), unique=True)))
                if outputs
                else (),
                error_transitions=tuple(draw(st.lists(st.sampled_from(outputs), unique=True)))
                if outputs
                else (),
                required_reliability=draw(st.none() | st.floats(0, 1)),
            )
        )
    conditions = {}
    for t in tids:
        if events and draw(st.booleans()):
            used = draw(st.lists(st.sampled_from(events), min_size=1, unique=True))
            conditions[t] = " and not ".join(used)
    control = [p.id for p in places if p.role is PlaceRole.CONTROL]
    interpretation = Interpretation(
        events=tuple(events),
        primitive_tasks=tuple(tasks),
        conditions=conditions,
        hidden=tuple(draw(st.lists(st.sampled_from(node_ids), unique=True, max_size=2))),
        goal_marking=draw(
            st.none() | st.dictionaries(st.sampled_from(pids), st.integers(0, 3), max_size=2)
        ),
        step_place=draw(st.sampled_from(control)) if control and draw(st.booleans()) else None,
    )
    timed = st.builds(
        TransitionTiming,
        kind=st.just(TransitionKind.TIMED),
        rate_per_s=st.none() | RATES,
        server=st.sampled_from(ServerSemantics),
        priority=st.integers(1, 3),
    )
    immediate = st.builds(
        TransitionTiming,
        kind=st.just(TransitionKind.IMMEDIATE),
        weight=st.none() | RATES,
        priority=st.integers(1, 3),
    )
    timing = Timing(
        transitions=draw(st.dictionaries(st.sampled_from(tids), timed | immediate, max_size=3))
        if tids
        else {},
        places=draw(
            st.dictionaries(
                st.sampled_from(pids), st.builds(PlaceTiming, rate_per_s=RATES), max_size=2
            )
        ),
    )
    layout = Layout(
        nodes=draw(st.dictionaries(st.sampled_from(node_ids), POINTS, max_size=len(node_ids))),
        arcs=draw(
            st.dictionaries(
                st.sampled_from(arc_ids),
                st.tuples(POINTS) | st.lists(POINTS, max_size=3).map(tuple),
                max_size=len(arc_ids),
            )
        )
        if arc_ids
        else {},
        labels=draw(st.dictionaries(IDS | st.sampled_from(node_ids), POINTS, max_size=3)),
    )
    return NetDocument(
        name=draw(NAMES),
        description=draw(st.text(max_size=20)),
        net=net,
        interpretation=interpretation,
        timing=timing,
        layout=layout,
    )


@settings(max_examples=150, derandomize=True, database=None, deadline=None)
@given(documents())
def test_generated_documents_round_trip(doc: NetDocument) -> None:
    assert _round_trip(doc) == doc


def test_ids_that_are_not_ncnames_are_renamed_in_the_file_only() -> None:
    doc = NetDocument(
        name="a <net> & more",
        net=PetriNet(
            places=(Place(id="p 1", name=" padded "), Place(id="a"), Place(id="x\x00y")),
            transitions=(Transition(id="1t"),),
            arcs=(
                Arc(id="a", source="p 1", target="1t"),
                Arc(id="p 1->1t-o", source="p 1", target="1t", kind=ArcKind.INHIBITOR),
            ),
        ),
    )
    text = document_to_pnml(doc)
    seen = read_ptnet(text)
    assert seen["payload"]["ids"] == {
        "p_1": "p 1",
        "x_y": "x\x00y",
        "_1t": "1t",
        "a-2": "a",
        "p_1-_1t-o": "p 1->1t-o",
    }
    assert seen["names"]["p_1"] == "padded" and seen["payload"]["names"] == {"p 1": " padded "}
    assert seen["payload"]["inhibitor_arcs"] == ["p 1->1t-o"]
    assert document_from_pnml(text) == doc

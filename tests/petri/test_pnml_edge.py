"""Edge cases that load: nested pages with reference nodes and duplicate arcs,
and the PIPE dialect's extras. Each expected document is written out by hand
from the fixture (nets/fixtures/pnml/), element by element."""

from __future__ import annotations

from pathlib import Path

from backend.petri import (
    Arc,
    ArcKind,
    Layout,
    NetDocument,
    PetriNet,
    Place,
    PlaceRole,
    Point,
    ServerSemantics,
    Timing,
    Transition,
    TransitionKind,
    TransitionTiming,
)
from backend.petri.io import load_net_file
from backend.petri.io.pnml import document_from_pnml, document_to_pnml

FIXTURES = Path(__file__).resolve().parents[2] / "nets" / "fixtures" / "pnml"


def test_nested_pages_references_and_duplicate_arcs() -> None:
    doc = load_net_file(FIXTURES / "nested_pages_references.pnml")
    expected = NetDocument(
        name="Nested pages",
        net=PetriNet(
            places=(
                Place(id="p1", name="start", initial_tokens=3),
                Place(id="p2", name="end"),
            ),
            transitions=(Transition(id="t1", name="go"),),
            arcs=(
                # a2 (2) + a3 via rp1b -> rp1 -> p1 and rt1 -> t1 (4) + a1 (1)
                Arc(id="a2", source="p1", target="t1", weight=7),
                Arc(id="a4", source="t1", target="p2"),
                Arc(id="a5", source="p2", target="t1"),
            ),
        ),
        layout=Layout(
            nodes={"p1": Point(x=10, y=20), "t1": Point(x=50.5, y=20)},
            arcs={"a4": (Point(x=60, y=30), Point(x=70, y=40.25))},
            labels={"p1": Point(x=5, y=-7.5)},
        ),
    )
    assert doc == expected


def test_pipe_dialect_features() -> None:
    doc = load_net_file(FIXTURES / "pipe_features.xml")
    expected = NetDocument(
        name="Net-One",
        net=PetriNet(
            places=(
                Place(id="P0", name="Café queue", initial_tokens=2, capacity=4),
                Place(id="P1", name="P1"),  # capacity 0 = unlimited
            ),
            transitions=(
                Transition(id="T0", name="serve"),
                Transition(id="T1", name="T1"),
                Transition(id="T2", name="T2"),
            ),
            arcs=(
                Arc(id="P0 to T0", source="P0", target="T0", weight=3),  # 1 + 2, merged
                Arc(id="P1 to T2", source="P1", target="T2", weight=3, kind=ArcKind.INHIBITOR),
                Arc(id="T0 to P1", source="T0", target="P1"),
                Arc(
                    id="P0 inhibits T0", source="P0", target="T0", weight=4, kind=ArcKind.INHIBITOR
                ),
            ),
        ),
        timing=Timing(
            transitions={
                "T0": TransitionTiming(rate_per_s=2.5, server=ServerSemantics.INFINITE),
                "T1": TransitionTiming(rate_per_s=5.0),  # the definition rate0
                "T2": TransitionTiming(kind=TransitionKind.IMMEDIATE, weight=0.25, priority=3),
            }
        ),
        layout=Layout(
            nodes={
                "P0": Point(x=100, y=50),
                "P1": Point(x=300, y=50),
                "T0": Point(x=200, y=50),
                "T1": Point(x=200, y=150),
                "T2": Point(x=200, y=250),
            },
            # arcpath's first and last points are the arc's ends, not waypoints
            arcs={"P0 to T0": (Point(x=150, y=10),)},
            labels={"P0": Point(x=-5, y=35)},
        ),
    )
    assert doc == expected


def test_text_input_ignores_the_encoding_declaration() -> None:
    """Decoded text says iso-8859-1 in its declaration; the text wins."""
    raw = (FIXTURES / "pipe_features.xml").read_bytes()
    from_text = document_from_pnml(raw.decode("latin-1"))
    assert from_text == document_from_pnml(raw)
    assert from_text.net.places[0].name == "Café queue"


def test_namespace_less_and_namespaced_files_read_alike() -> None:
    body = (
        '<net id="n" type="{type}"><page id="g"><place id="p"><initialMarking><text>4'
        '</text></initialMarking></place><transition id="t"/>'
        '<arc id="a" source="p" target="t"><inscription><text>2</text></inscription></arc>'
        "</page></net>"
    )
    plain = document_from_pnml("<pnml>" + body.format(type="P/T net") + "</pnml>")
    spaced = document_from_pnml(
        '<pnml xmlns="http://www.pnml.org/version-2009/grammar/pnml">'
        + body.format(type="http://www.pnml.org/version-2009/grammar/ptnet")
        + "</pnml>"
    )
    assert plain == spaced
    assert plain.net.arcs[0].weight == 2
    assert plain.net.places[0].initial_tokens == 4


def test_edge_fixtures_round_trip() -> None:
    for name in ("nested_pages_references.pnml", "pipe_features.xml"):
        doc = load_net_file(FIXTURES / name)
        assert document_from_pnml(document_to_pnml(doc)) == doc


def test_structure_edited_by_another_tool_wins_over_the_rtm_block() -> None:
    """A tool that keeps the rtm block but adds a place and an arc: the
    standard elements carry the structure, the block the rtm extras."""
    doc = NetDocument(
        name="edited",
        net=PetriNet(
            places=(Place(id="p", role=PlaceRole.CONTROL, capacity=2),),
            transitions=(Transition(id="t"),),
            arcs=(Arc(id="a", source="p", target="t"),),
        ),
    )
    text = document_to_pnml(doc)
    added = '<place id="q"><initialMarking><text>5</text></initialMarking></place>'
    added += '<arc id="b" source="t" target="q"><inscription><text>2</text></inscription></arc>'
    edited = document_from_pnml(text.replace("</page>", added + "</page>"))
    assert edited.net.places == (
        Place(id="p", role=PlaceRole.CONTROL, capacity=2),
        Place(id="q", initial_tokens=5),
    )
    assert edited.net.arcs[1] == Arc(id="b", source="t", target="q", weight=2)
    assert edited.name == "edited"

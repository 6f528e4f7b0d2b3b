"""Malformed and unsupported PNML: each is a NetError naming the element and
the problem (fixtures in nets/fixtures/pnml/), never a traceback."""

from __future__ import annotations

from pathlib import Path

import pytest

from backend.petri import NetError
from backend.petri.io import load_net_file, load_net_text
from backend.petri.io.pnml import document_from_pnml

FIXTURES = Path(__file__).resolve().parents[2] / "nets" / "fixtures" / "pnml"

# file -> (element, fragments the problem must contain)
CASES: dict[str, tuple[str, tuple[str, ...]]] = {
    "bad_xml.pnml": ("document", ("invalid XML at line 4 column 35", "mismatched tag")),
    "billion_laughs.pnml": ("document", ("line 2", "DOCTYPE", "refuses")),
    "external_entity.pnml": ("document", ("line 2", "DOCTYPE")),
    "root_not_pnml.pnml": ("document", ("root element is <petrinet>, not <pnml>",)),
    "no_net.pnml": ("pnml", ("no <net> element",)),
    "two_nets.pnml": ("pnml", ("2 <net> elements", "one net per file")),
    "symmetric_net.pnml": ("net col", ("symmetricnet", "high-level", "P/T")),
    "place_without_id.pnml": ("place at line 6", ("missing id attribute",)),
    "arc_without_id.pnml": ("arc at line 7", ("missing id attribute",)),
    "duplicate_id.pnml": ("transition x", ("duplicate id", "line 8", "place at line 5")),
    "arc_target_missing.pnml": ("arc a12", ("target 'p9' does not exist", "line 7")),
    "arc_source_attribute_missing.pnml": ("arc a1", ("missing source attribute",)),
    "arc_place_to_place.pnml": ("arc a1", ("joins two places", "'p1' -> 'p2'")),
    "arc_transition_to_transition.pnml": ("arc a1", ("joins two transitions",)),
    "negative_marking.pnml": ("place p1", ("initial marking -1 is negative",)),
    "fractional_marking.pnml": (
        "place p1",
        ("initial marking '1.5' is not a non-negative integer",),
    ),
    "word_marking.pnml": ("place p1", ("initial marking 'many' is not a non-negative integer",)),
    "zero_weight.pnml": ("arc a1", ("weight 0 must be at least 1",)),
    "negative_weight.pnml": ("arc a1", ("weight -2 is negative",)),
    "fractional_weight.pnml": ("arc a1", ("weight '2.5' is not a non-negative integer",)),
    "bad_position.pnml": ("place p1", ("position x 'abc' is not a finite number",)),
    "reference_missing.pnml": ("referencePlace rp", ("refers to 'p9', which does not exist",)),
    "reference_cycle.pnml": ("referencePlace ra", ("reference cycle: ra -> rb -> ra",)),
    "reference_wrong_kind.pnml": (
        "referencePlace rp",
        ("refers to the transition 't1', not a place",),
    ),
    "pipe_coloured_marking.xml": (
        "place P0",
        ("coloured tokens are not supported", "'Default,2,Red,1'", "class 'Red'"),
    ),
    "pipe_coloured_arc.xml": (
        "arc P0 to T0",
        ("coloured tokens are not supported", "2 token(s) of class 'Red'"),
    ),
    "pipe_odd_class_list.xml": ("place P0", ("not a list of token-class and count pairs",)),
    "pipe_over_capacity.xml": ("net.places[P0]", ("initial_tokens 5 exceeds capacity 3",)),
    "pipe_inhibitor_from_transition.xml": (
        "arc T0 to P0",
        ("inhibitor arc must go from a place to a transition",),
    ),
    "pipe_reset_arc.xml": ("arc P0 to T0", ("arc type 'reset' is not supported",)),
    "pipe_bad_rate.xml": ("transition T0", ("rate 'fast' is not a finite number",)),
    "pipe_bad_timed.xml": ("transition T0", ("timed 'maybe' is not true or false",)),
    "rtm_bad_payload.pnml": ("toolspecific rtm (line 4)", ("invalid JSON payload",)),
    "rtm_future_version.pnml": ("toolspecific rtm (line 4)", ("version '2' is not supported",)),
    "rtm_payload_unknown_place.pnml": ("toolspecific rtm", ("places: no place 'p7'",)),
}


def test_every_error_fixture_has_a_case() -> None:
    loadable = {"nested_pages_references.pnml", "pipe_features.xml"}
    assert {p.name for p in FIXTURES.iterdir()} - loadable == set(CASES)


@pytest.mark.parametrize("name", sorted(CASES))
def test_malformed_file_is_refused_with_a_clear_error(name: str) -> None:
    element, fragments = CASES[name]
    with pytest.raises(NetError) as err:
        document_from_pnml((FIXTURES / name).read_bytes())
    assert err.value.element == element
    for fragment in fragments:
        assert fragment in err.value.problem


@pytest.mark.parametrize("name", ["arc_target_missing.pnml", "billion_laughs.pnml"])
def test_file_errors_name_the_file(name: str) -> None:
    with pytest.raises(NetError) as err:
        load_net_file(FIXTURES / name)
    assert str(err.value).startswith(name + ": ")


def test_the_brief_example_message() -> None:
    with pytest.raises(NetError) as err:
        document_from_pnml((FIXTURES / "arc_target_missing.pnml").read_text())
    assert str(err.value).startswith("arc a12: target 'p9' does not exist")


def test_billion_laughs_is_refused_before_any_expansion() -> None:
    """Refused at the DOCTYPE, whatever the encoding: here as UTF-16."""
    text = (
        (FIXTURES / "billion_laughs.pnml")
        .read_text()
        .replace('version="1.0"', 'version="1.0" encoding="UTF-16"', 1)
    )
    with pytest.raises(NetError, match="DOCTYPE"):
        document_from_pnml(text.encode("utf-16"))


@pytest.mark.parametrize(
    ("text", "element", "fragment"),
    [
        ("", "document", "invalid XML at line 1 column 1: no element found"),
        (
            "<pnml><net id='n'><place id='p'>&nbsp;</place></net></pnml>",
            "document",
            "undefined entity",
        ),
        (
            "<pnml><net id='n'><place id=' p'/></net></pnml>",
            "place at line 1",
            "surrounding whitespace",
        ),
        (
            f"<pnml><net id='n'><place id='{'p' * 401}'/></net></pnml>",
            "place at line 1",
            "longer than 400",
        ),
        (
            "<pnml><net id='n'><referencePlace id='r'/></net></pnml>",
            "referencePlace r",
            "missing ref",
        ),
        (
            "<pnml><net id='n'><place id='p'/><transition id='t'/>"
            "<arc id='a' source='p' target='t'><graphics><position x='1' y='nan'/></graphics></arc>"
            "</net></pnml>",
            "arc a",
            "waypoint y 'nan' is not a finite number",
        ),
        (
            "<pnml><net id='n'><place id='p'/><transition id='t'><rate><value>0</value></rate>"
            "</transition></net></pnml>",
            "transition t",
            "rate 0.0 must be positive",
        ),
        (
            "<pnml><net id='n'><transition id='t'><priority><value>0</value></priority>"
            "<timed><value>false</value></timed></transition></net></pnml>",
            "transition t",
            "priority 0 of an immediate transition must be >= 1",
        ),
        (
            "<pnml><net id='n'><transition id='t'><priority><value>high</value></priority>"
            "</transition></net></pnml>",
            "transition t",
            "priority 'high' is not an integer",
        ),
        (
            "<pnml><net id='n'><toolspecific tool='rtm' version='1'>[]</toolspecific></net></pnml>",
            "toolspecific rtm (line 1)",
            "must be a JSON object",
        ),
        (
            "<pnml><net id='n'><toolspecific tool='rtm' version='1'>{\"name\": 3}</toolspecific>"
            "</net></pnml>",
            "toolspecific rtm (line 1)",
            "name: Input should be a valid string",
        ),
        (
            "<pnml><net id='n'><toolspecific tool='rtm' version='1'>{\"name\": \"n\"}</toolspecific>"
            "<toolspecific tool='rtm' version='1'>{\"name\": \"n\"}</toolspecific></net></pnml>",
            "toolspecific rtm (line 1)",
            "two rtm blocks",
        ),
        (
            "<pnml><net id='n'><toolspecific tool='rtm' version='1'>{\"name\": \"n\", "
            '"ids": {"q": "p"}}</toolspecific><place id=\'p\'/></net></pnml>',
            "toolspecific rtm",
            "no element has the PNML id 'q'",
        ),
        (
            "<pnml><net id='n'><toolspecific tool='rtm' version='1'>{\"name\": \"n\", "
            '"inhibitor_arcs": ["a9"]}</toolspecific><place id=\'p\'/></net></pnml>',
            "toolspecific rtm",
            "inhibitor_arcs: no arc 'a9'",
        ),
    ],
)
def test_inline_malformed_input(text: str, element: str, fragment: str) -> None:
    with pytest.raises(NetError) as err:
        document_from_pnml(text)
    assert err.value.element == element
    assert fragment in err.value.problem


def test_load_net_text_dispatches_xml_to_the_pnml_reader() -> None:
    doc = load_net_text(b"  <pnml><net id='n'><place id='p'/></net></pnml>")
    assert doc.net.place_ids == ("p",)
    with pytest.raises(NetError, match="root element is <html>"):
        load_net_text(b"<html><body/></html>")


PNML_TEXT = "<pnml><net id='n'><place id='p'/><place id='q'/></net></pnml>"


@pytest.mark.parametrize(
    "raw",
    [
        b"\xef\xbb\xbf" + PNML_TEXT.encode(),  # UTF-8 with a byte-order mark (Windows editors)
        ("<?xml version='1.0' encoding='UTF-16'?>" + PNML_TEXT).encode("utf-16"),  # BOM + LE
        ("<?xml version='1.0' encoding='UTF-16'?>" + PNML_TEXT).encode("utf-16-be"),
    ],
    ids=["utf8-bom", "utf16", "utf16be-no-bom"],
)
def test_xml_with_a_byte_order_mark_or_in_utf16_is_read(raw: bytes) -> None:
    # used to be "neither a JSON net document nor a PNML (XML) file": the
    # format was sniffed from the first raw byte, which is the BOM
    assert load_net_text(raw).net.place_ids == ("p", "q")


def test_json_with_a_byte_order_mark_is_read(tmp_path: Path) -> None:
    f = tmp_path / "n.json"
    f.write_bytes(b"\xef\xbb\xbf" + b'{"net": {"places": [{"id": "p", "initial_tokens": 2}]}}')
    assert load_net_file(f).net.places[0].initial_tokens == 2

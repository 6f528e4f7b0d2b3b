"""Net documents: validation at the boundary, JSON round trip, the published schema."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from backend.petri import NetError, document_from_dict, document_from_json, document_to_json
from backend.petri.document import json_schema
from tests.conftest import net_doc, task

ROOT = Path(__file__).resolve().parents[2]


def _doc(**parts: object) -> dict:
    base = net_doc(
        "p1>t1>p2 p1>t2",
        name=None,
        marking={"p1": 1},
        tasks=[task("p1", {"name": "a1", "cost": 2, "reliability": 0.9}, ok=["t1"], error=["t2"])],
        interpretation={
            "events": ["done", "timeout"],
            "conditions": {"t1": "done", "t2": "timeout and not done"},
        },
    )
    for key, value in parts.items():
        base[key] = value
    return base


def test_a_valid_document_round_trips_through_json() -> None:
    doc = document_from_dict(_doc())
    again = document_from_json(document_to_json(doc))
    assert again == doc
    assert doc.net.arcs[0].id == "p1->t1"
    assert str(doc.conditions()["t2"]) == "timeout and not done"


def _net_with(**net_changes: object) -> dict:
    d = _doc()
    d["net"] = {**d["net"], **net_changes}
    return d


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"arcs": [{"source": "p1", "target": "t9"}]}, "arc p1->t9: target 't9' does not exist"),
        ({"arcs": [{"source": "px", "target": "t1"}]}, "arc px->t1: source 'px' does not exist"),
        ({"arcs": [{"source": "p1", "target": "p2"}]}, "arc p1->p2: joins two places"),
        ({"arcs": [{"source": "t1", "target": "t2"}]}, "arc t1->t2: joins two transitions"),
        (
            {"arcs": [{"source": "p1", "target": "t1", "weight": -2}]},
            "net.arcs[p1->t1].weight: Input should be greater than or equal to 1",
        ),
        (
            {"arcs": [{"source": "t1", "target": "p1", "kind": "inhibitor"}]},
            "inhibitor arc must go from a place to a transition",
        ),
        (
            {"arcs": [{"source": "p1", "target": "t1"}, {"source": "p1", "target": "t1"}]},
            "duplicate arc id",
        ),
        (
            {"places": [{"id": "p1"}, {"id": "p1"}], "arcs": []},
            "p1: duplicate id",
        ),
        (
            {"places": [{"id": "p1", "initial_tokens": -1}], "arcs": []},
            "net.places[p1].initial_tokens: Input should be greater than or equal to 0",
        ),
        (
            {"places": [{"id": "p1", "initial_tokens": 3, "capacity": 2}], "arcs": []},
            "exceeds capacity 2",
        ),
    ],
)
def test_structural_errors_name_the_element(change: dict, message: str) -> None:
    d = _net_with(**change)
    d["interpretation"] = {}
    with pytest.raises(NetError) as info:
        document_from_dict(d)
    assert message in str(info.value)


@pytest.mark.parametrize(
    ("interp", "message"),
    [
        ({"conditions": {"t1": "done and"}}, "transition t1: expected an event name"),
        (
            {"conditions": {"t1": "gripped"}},
            "transition t1: condition uses undeclared event(s) gripped",
        ),
        ({"conditions": {"t9": "done"}}, "condition of t9: no such transition"),
        (
            {"primitive_tasks": [{"place": "p2", "actions": [{"name": "x"}]}]},
            "primitive task p2: place role is 'resource'",
        ),
        (
            {
                "primitive_tasks": [
                    {"place": "p1", "actions": [{"name": "x"}], "success_transitions": ["t9"]}
                ]
            },
            "success transition 't9' does not exist",
        ),
        ({"primitive_tasks": [{"place": "p1", "actions": []}]}, "actions"),
        (
            {"primitive_tasks": [{"place": "p1", "actions": [{"name": "x", "reliability": 1.5}]}]},
            "reliability: Input should be less than or equal to 1",
        ),
        ({"hidden": ["zz"]}, "hidden element zz: no such place or transition"),
        ({"step_place": "p2"}, "step_place p2: must be a control place"),
    ],
)
def test_interpretation_errors_name_the_element(interp: dict, message: str) -> None:
    d = _doc()
    d["interpretation"] = {**d["interpretation"], **interp}
    with pytest.raises(NetError) as info:
        document_from_dict(d)
    assert message in str(info.value)


def test_timing_and_layout_must_refer_to_existing_elements() -> None:
    with pytest.raises(NetError, match="timing of t9: no such transition"):
        document_from_dict(_doc(timing={"transitions": {"t9": {"rate_per_s": 1.0}}}))
    with pytest.raises(NetError, match="a timed transition takes a rate, not a weight"):
        document_from_dict(_doc(timing={"transitions": {"t1": {"kind": "timed", "weight": 1.0}}}))
    with pytest.raises(NetError, match="layout of q: no such place or transition"):
        document_from_dict(_doc(layout={"nodes": {"q": {"x": 0, "y": 0}}}))


def test_bad_json_reports_line_and_column() -> None:
    with pytest.raises(NetError, match="invalid JSON at line 2 column"):
        document_from_json('{"net":\n  {,}}')
    with pytest.raises(NetError, match="must be a JSON object"):
        document_from_json("[1, 2]")
    with pytest.raises(NetError, match="format"):
        document_from_dict({"format": "something-else"})


def test_published_schema_is_current() -> None:
    """docs/net.schema.json is what the models generate (regenerate with `rtm schema`)."""
    published = json.loads((ROOT / "docs" / "net.schema.json").read_text(encoding="utf-8"))
    assert published == json.loads(json.dumps(json_schema()))


def _required_missing(value: object, schema: dict, defs: dict, where: str) -> list[str]:
    """The 'required' keys of the schema missing in value, recursively (objects,
    arrays, $ref, anyOf, additionalProperties): enough of JSON Schema for the
    net document, without a validator dependency."""
    if "$ref" in schema:
        return _required_missing(value, defs[schema["$ref"].split("/")[-1]], defs, where)
    if "anyOf" in schema:
        tries = [_required_missing(value, s, defs, where) for s in schema["anyOf"]]
        return min(tries, key=len)
    out: list[str] = []
    if isinstance(value, dict) and schema.get("type") == "object":
        out += [f"{where}.{k}" for k in schema.get("required", []) if k not in value]
        props = schema.get("properties", {})
        extra = schema.get("additionalProperties")
        for k, v in value.items():
            sub = props.get(k, extra if isinstance(extra, dict) else None)
            if sub is not None:
                out += _required_missing(v, sub, defs, f"{where}.{k}")
    elif isinstance(value, list) and isinstance(schema.get("items"), dict):
        for i, v in enumerate(value):
            out += _required_missing(v, schema["items"], defs, f"{where}[{i}]")
    return out


@pytest.mark.parametrize(
    "path",
    sorted((ROOT / "nets" / "examples").rglob("*.json")),
    ids=lambda p: str(p.relative_to(ROOT / "nets" / "examples")),
)
def test_example_nets_meet_the_published_schema(path: Path) -> None:
    """The nets of nets/examples/exec/ write arcs without an id, which the
    loader defaults to SOURCE->TARGET; the schema used to require one, so
    the shipped examples did not validate against the published contract."""
    schema = json.loads((ROOT / "docs" / "net.schema.json").read_text(encoding="utf-8"))
    raw = json.loads(path.read_text(encoding="utf-8"))
    assert _required_missing(raw, schema, schema["$defs"], "$") == []
    document_from_dict(raw)


def test_an_arc_without_id_gets_source_to_target() -> None:
    doc = document_from_dict(
        {
            "net": {
                "places": [{"id": "p"}],
                "transitions": [{"id": "t"}],
                "arcs": [{"source": "p", "target": "t"}, {"source": "t", "target": "p"}],
            }
        }
    )
    assert [a.id for a in doc.net.arcs] == ["p->t", "t->p"]
    schema = json_schema()
    assert "id" not in schema["$defs"]["Arc"]["required"]

"""The layout's folds (macro-places, paper II.C Fig. 1 b): optional and
backwards compatible, kept by the JSON round trip, refused with the fold
named when they overlap."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from backend.petri import NetError, document_from_dict, document_from_json, document_to_json

ROOT = Path(__file__).resolve().parents[2]
FIG1B = ROOT / "nets" / "examples" / "fig1b.json"


def _fig1b(**layout: object) -> dict:
    data = json.loads(FIG1B.read_text(encoding="utf-8"))
    data["layout"].update(layout)
    return data


def test_a_document_written_before_folds_existed_loads_with_none() -> None:
    data = _fig1b()
    assert "folds" not in data["layout"]
    doc = document_from_dict(data)
    assert doc.layout.folds == {}
    # Everything else of the layout is what the file says.
    assert {k: (p.x, p.y) for k, p in doc.layout.nodes.items()} == {
        k: (p["x"], p["y"]) for k, p in data["layout"]["nodes"].items()
    }


def test_folds_survive_the_json_round_trip() -> None:
    nodes = sorted(json.loads(FIG1B.read_text(encoding="utf-8"))["layout"]["nodes"])
    members = tuple(nodes[:3])
    doc = document_from_dict(_fig1b(folds={"macro1": list(members)}))
    assert doc.layout.folds == {"macro1": members}
    again = document_from_json(document_to_json(doc))
    assert again == doc
    assert json.loads(document_to_json(again))["layout"]["folds"] == {"macro1": list(members)}


@pytest.mark.parametrize(
    ("folds", "message"),
    [
        ({"m1": ["a", "a"]}, "fold m1: member a is listed twice"),
        ({"m1": ["a", "b"], "m2": ["b", "c"]}, "fold m2: member b is listed also in fold m1"),
        ({"m1": ["m1", "b"]}, "fold m1: a fold cannot contain itself"),
        ({"m1": ["a", "b"], "m2": ["m1", "c"]}, "fold m1: is a member of fold m2"),
        ({"m1": []}, "layout.folds.m1"),
        ({" m1": ["a"]}, "layout.folds"),
    ],
)
def test_overlapping_or_empty_folds_are_refused_naming_the_fold(folds: dict, message: str) -> None:
    with pytest.raises(NetError) as err:
        document_from_dict(_fig1b(folds=folds))
    assert message in str(err.value)


def test_a_fold_naming_a_missing_node_or_reusing_an_id_is_refused() -> None:
    nodes = sorted(json.loads(FIG1B.read_text(encoding="utf-8"))["layout"]["nodes"])
    with pytest.raises(NetError, match=r"fold m1: no such place or transition 'ghost'"):
        document_from_dict(_fig1b(folds={"m1": [nodes[0], "ghost"]}))
    with pytest.raises(NetError, match=rf"fold {nodes[0]}: its id is already the id"):
        document_from_dict(_fig1b(folds={nodes[0]: [nodes[1]]}))


def test_folds_survive_the_pnml_round_trip() -> None:
    from backend.petri.io.pnml import document_from_pnml, document_to_pnml

    nodes = sorted(json.loads(FIG1B.read_text(encoding="utf-8"))["layout"]["nodes"])
    doc = document_from_dict(_fig1b(folds={"macro1": nodes[:2], "macro2": nodes[2:4]}))
    again = document_from_pnml(document_to_pnml(doc))
    assert again.layout.folds == doc.layout.folds

"""Elements validated from the same keys share one fields-set object, and
every element still reports exactly the keys its input gave."""

from __future__ import annotations

from backend.petri.document import document_from_dict


def _doc():
    return document_from_dict(
        {
            "net": {
                "places": [
                    {"id": "a", "initial_tokens": 1},
                    {"id": "b", "initial_tokens": 0},
                    {"id": "c"},
                    {"id": "d", "initial_tokens": 2},
                ],
                "transitions": [{"id": "t"}, {"id": "u", "name": "U"}],
                "arcs": [
                    {"source": "a", "target": "t"},
                    {"source": "t", "target": "b", "weight": 2},
                    {"source": "b", "target": "u"},
                    {"source": "u", "target": "a"},
                ],
            }
        }
    )


def test_fields_sets_are_shared_and_still_exact() -> None:
    places = _doc().net.places
    assert [sorted(p.model_fields_set) for p in places] == [
        ["id", "initial_tokens"],
        ["id", "initial_tokens"],
        ["id"],
        ["id", "initial_tokens"],
    ]
    a, b, _, d = places
    assert a.model_fields_set is b.model_fields_set  # one object for equal sets
    # the set after a different one is shared again only when equal to the last
    assert d.model_fields_set == a.model_fields_set
    arcs = _doc().net.arcs
    assert sorted(arcs[1].model_fields_set) == ["id", "source", "target", "weight"]
    assert sorted(arcs[0].model_fields_set) == ["id", "source", "target"]


def test_a_copy_with_an_update_does_not_touch_the_shared_set() -> None:
    a, b, *_ = _doc().net.places
    changed = a.model_copy(update={"capacity": 5})
    assert "capacity" in changed.model_fields_set
    assert "capacity" not in a.model_fields_set and "capacity" not in b.model_fields_set
    assert a.model_dump(exclude_unset=True) == {"id": "a", "initial_tokens": 1}
    assert b.model_dump(exclude_unset=True) == {"id": "b", "initial_tokens": 0}

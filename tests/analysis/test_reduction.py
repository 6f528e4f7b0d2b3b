"""Macro-place reduction (paper II.A, Fig. 1): Fig. 1 a) must reduce to the
structure of Fig. 1 b) with the paper's macro-place strings."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from backend.analysis.language import text
from backend.analysis.reduction import reduce_concurrency
from backend.petri.document import NetDocument, document_from_dict
from backend.petri.errors import NetError
from backend.petri.io import load_net_file

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "nets" / "examples"


def net_doc(
    arcs: list[tuple[str, str]] | list[tuple[str, str, int]],
    marked: tuple[str, ...] = ("p1",),
    conditions: dict[str, str] | None = None,
    resources: tuple[str, ...] = (),
    tokens: dict[str, int] | None = None,
) -> NetDocument:
    """Places named p*/r* and transitions t* taken from the arcs; p* are tasks."""
    nodes = {n for a in arcs for n in a[:2]}
    transitions = sorted(n for n in nodes if n.startswith("t"))
    places = sorted(n for n in nodes if not n.startswith("t"))
    tokens = tokens or {}
    arc_list: list[dict[str, Any]] = [
        {"source": a[0], "target": a[1], **({"weight": a[2]} if len(a) > 2 else {})}  # type: ignore[misc]
        for a in arcs
    ]
    events = sorted({e for c in (conditions or {}).values() for e in c.replace("not", " ").split()})
    return document_from_dict(
        {
            "net": {
                "places": [
                    {
                        "id": p,
                        "initial_tokens": tokens.get(p, int(p in marked)),
                        "role": "resource" if p in resources else "primitive_task",
                    }
                    for p in places
                ],
                "transitions": [{"id": t} for t in transitions],
                "arcs": arc_list,
            },
            "interpretation": {"events": events, "conditions": conditions or {}},
        }
    )


def structure(net: Any) -> tuple[set[str], set[str], set[tuple[str, str, int, str]]]:
    return (
        set(net.place_ids),
        set(net.transition_ids),
        {(a.source, a.target, a.weight, a.kind.value) for a in net.arcs},
    )


def test_fig1a_reduces_to_fig1b() -> None:
    a = load_net_file(EXAMPLES / "fig1a.json")
    b = load_net_file(EXAMPLES / "fig1b.json")
    red = reduce_concurrency(a)
    assert structure(red.net) == structure(b.net)
    assert red.net.initial_marking() == b.net.initial_marking()
    assert red.conditions == dict(b.interpretation.conditions) == {"t13": "e", "t15": "not e"}
    # The paper's strings: pi9 = (pi2 pi4) || (pi3 (pi5 || pi6)), pi10 = (pi2 pi4) || (pi3 pi7).
    assert {m.place: text(m.body) for m in red.macros.values()} == {
        "p9": "(p2 p4) || (p3 (p5 || p6))",
        "p10": "(p2 p4) || (p3 p7)",
    }
    assert {m.place: m.condition for m in red.macros.values()} == {"p9": "e", "p10": "not e"}
    assert red.origin == {
        "t13": ("t1", "t3"),
        "t43": ("t4", "t3"),
        "t15": ("t1", "t5"),
        "t65": ("t6", "t5"),
    }
    assert red.dropped == ()
    assert red.task_places == {"p1", "p8"}
    # Macro-places are named with the conditions that select them.
    names = {p.id: p.name for p in red.net.places}
    assert "[e]" in names["p9"] and "[not e]" in names["p10"]


def test_net_without_forks_is_unchanged() -> None:
    doc = net_doc([("p1", "t1"), ("t1", "p2"), ("p2", "t2"), ("t2", "p1")])
    red = reduce_concurrency(doc)
    assert structure(red.net) == structure(doc.net)
    assert red.macros == {}


def test_plain_fork_join_keeps_the_fork_and_join_ids() -> None:
    doc = net_doc(
        [("p1", "t1"), ("t1", "p2"), ("t1", "p3"), ("p2", "t2"), ("p3", "t2"), ("t2", "p4")]
    )
    red = reduce_concurrency(doc)
    assert structure(red.net) == (
        {"p1", "p4", "p5"},
        {"t1", "t2"},
        {
            ("p1", "t1", 1, "normal"),
            ("t1", "p5", 1, "normal"),
            ("p5", "t2", 1, "normal"),
            ("t2", "p4", 1, "normal"),
        },
    )
    assert text(red.macros["p5"].body) == "p2 || p3"


def test_nested_fork_that_closes_on_its_own() -> None:
    # t1 forks p2, p3; p3 forks by t3 into p5, p6 that join at t6 into p7; t4 joins p2, p7.
    doc = net_doc(
        [
            ("p1", "t1"),
            ("t1", "p2"),
            ("t1", "p3"),
            ("p3", "t3"),
            ("t3", "p5"),
            ("t3", "p6"),
            ("p5", "t6"),
            ("p6", "t6"),
            ("t6", "p7"),
            ("p2", "t4"),
            ("p7", "t4"),
            ("t4", "p8"),
        ]
    )
    red = reduce_concurrency(doc)
    assert [text(m.body) for m in red.macros.values()] == ["p2 || (p3 (p5 || p6) p7)"]
    assert set(red.net.place_ids) == {"p1", "p8", "p9"}


def test_resource_outputs_are_not_forks_and_inner_resources_fold_onto_entry_and_exit() -> None:
    # t1 forks tasks p2, p3 and releases r1; t2 (inside) takes r2 and t4 gives it back later.
    doc = net_doc(
        [
            ("p1", "t1"),
            ("t1", "p2"),
            ("t1", "p3"),
            ("t1", "r1"),
            ("p2", "t2"),
            ("r2", "t2"),
            ("t2", "p4"),
            ("p4", "t4"),
            ("p3", "t4"),
            ("t4", "p5"),
            ("t4", "r2"),
            ("p5", "t5"),
            ("t5", "r3"),
        ],
        marked=("p1", "r2"),
        resources=("r1", "r2", "r3"),
    )
    red = reduce_concurrency(doc)
    (macro,) = red.macros
    arcs = structure(red.net)[2]
    assert ("t1", "r1", 1, "normal") in arcs
    assert ("t4", "r2", 1, "normal") in arcs  # the join's own release stays on the exit
    assert ("r2", "t1", 1, "normal") in arcs  # t2 took r2 inside: folded onto the entry
    assert text(red.macros[macro].body) == "(p2 p4) || p3"


def test_error_exits_inside_branches_are_dropped_and_listed() -> None:
    arcs = [
        ("p1", "t1"),
        ("t1", "p2"),
        ("t1", "p3"),
        ("p2", "t4"),
        ("p3", "t4"),
        ("t4", "p4"),
        ("p3", "terr"),
        ("terr", "p9"),
    ]
    red = reduce_concurrency(net_doc(arcs))
    assert [text(m.body) for m in red.macros.values()] == ["p2 || p3"]
    assert len(red.dropped) == 1
    assert red.dropped[0].choices == ("terr",)
    assert "p9 is a dead end" in red.dropped[0].reason
    # The error exit left with its branch place; its target stays, unreachable.
    assert "terr" not in red.net.transition_ids and "p9" in red.net.place_ids


FORK = [("p1", "t1"), ("t1", "p2"), ("t1", "p3")]
"""p1 forks by t1 into the branches p2 and p3."""


@pytest.mark.parametrize(
    ("arcs", "marked", "message"),
    [
        pytest.param(
            [*FORK, ("p2", "t2"), ("t2", "p4")],
            ("p1",),
            r"transition t1: its concurrent branches never meet",
            id="branches that never join",
        ),
        pytest.param(
            [
                *(*FORK, ("p2", "t4"), ("p3", "t4"), ("t4", "p4")),
                *(("p2", "tfail"), ("tfail", "p6"), ("p6", "tretry"), ("tretry", "p2")),
            ],
            ("p1",),
            r"place p2: inside the concurrent branches of t1 but also fed by transition tretry",
            id="a loop into a branch",
        ),
        pytest.param(
            [
                *(("p1", "t1"), ("t1", "p2", 2), ("t1", "p3")),
                *(("p2", "t2", 2), ("p3", "t2"), ("t2", "p4")),
            ],
            ("p1",),
            r"transition t1: arc weight 2 with primitive-task place p2",
            id="weighted arcs in branches",
        ),
        pytest.param(
            [*FORK, ("p2", "t2"), ("p3", "t2"), ("t2", "p4")],
            ("p1", "p3"),
            "place p3: holds initial tokens",
            id="initial tokens inside branches",
        ),
    ],
)
def test_branches_that_cannot_be_reduced_are_an_error_naming_why(
    arcs: list[tuple[str, str]], marked: tuple[str, ...], message: str
) -> None:
    with pytest.raises(NetError, match=message):
        reduce_concurrency(net_doc(arcs, marked=marked))


def test_conditions_of_the_fork_and_of_each_choice_are_merged() -> None:
    arcs = [
        ("p1", "t1"),
        ("t1", "p2"),
        ("t1", "p3"),
        ("p3", "t3"),
        ("t3", "p5"),
        ("p3", "t5"),
        ("t5", "p6"),
        ("p3", "t7"),
        ("t7", "p7"),
        ("p2", "t4"),
        ("p5", "t4"),
        ("p2", "t6"),
        ("p6", "t6"),
        ("p2", "t8"),
        ("p7", "t8"),
        ("t4", "p8"),
        ("t6", "p8"),
        ("t8", "p8"),
    ]
    conditions = {
        "t1": "go",
        "t3": "a or b",
        "t5": "not (a or b) and c",
        "t7": "not a and not b and not c",
    }
    red = reduce_concurrency(net_doc(arcs, conditions=conditions))
    got = {red.origin[t]: c for t, c in red.conditions.items()}
    assert got == {
        ("t1", "t3"): "go and (a or b)",
        ("t1", "t5"): "go and not (a or b) and c",
        ("t1", "t7"): "go and not a and not b and not c",
    }


def test_very_long_branches_are_a_clear_error_not_a_crash() -> None:
    n = 3000
    arcs = [("p1", "t1"), ("t1", "pa0"), ("t1", "pb"), ("pb", "tj")]
    arcs += [(f"pa{i}", f"ta{i}") for i in range(n)] + [(f"ta{i}", f"pa{i + 1}") for i in range(n)]
    arcs += [(f"pa{n}", "tj"), ("tj", "pz")]
    doc = net_doc(arcs)
    with pytest.raises(NetError, match="transition t1: its concurrent branches are too long"):
        reduce_concurrency(doc)

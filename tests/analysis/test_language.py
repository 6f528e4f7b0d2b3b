"""The task language read from the coverability tree (paper II.A, III.B),
against brute-force enumeration of firing sequences and counted cycles."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.analysis.language import (
    Macro,
    Par,
    Seq,
    Symbol,
    generate_language,
    text,
    to_data,
)
from backend.analysis.reduction import ReducedNet, reduce_concurrency
from backend.petri.document import NetDocument, document_from_dict
from backend.petri.errors import NetError
from backend.petri.io import load_net_file
from backend.petri.marking import Marking
from backend.petri.net import PlaceRole
from backend.petri.semantics import enabled_transitions, fire

ROOT = Path(__file__).resolve().parents[2]
FIG1A = ROOT / "nets" / "examples" / "fig1a.json"


def doc_from(
    arcs: list[tuple[str, str]],
    marked: dict[str, int],
    resources: frozenset[str] = frozenset(),
) -> NetDocument:
    nodes = {n for a in arcs for n in a} | set(marked)
    return document_from_dict(
        {
            "net": {
                "places": [
                    {
                        "id": p,
                        "initial_tokens": marked.get(p, 0),
                        "role": "resource" if p in resources else "primitive_task",
                    }
                    for p in sorted(n for n in nodes if not n.startswith("t"))
                ],
                "transitions": [{"id": t} for t in sorted(n for n in nodes if n.startswith("t"))],
                "arcs": [{"source": s, "target": t} for s, t in arcs],
            }
        }
    )


def brute_strings(red: ReducedNet) -> set[str]:
    """Every maximal firing sequence of an acyclic net, one symbol per marking,
    by the reference firing rule (independent of the coverability tree)."""
    net = red.net
    tasks = {p.id for p in net.places if p.role is PlaceRole.PRIMITIVE_TASK}

    def symbol(m: Marking) -> str:
        marked = [p for p in m if p in tasks]
        assert len(marked) <= 1
        if not marked:
            return ""
        p = marked[0]
        return f"({text(red.macros[p].body)})" if p in red.macros else p

    def walk(m: Marking) -> Iterator[list[str]]:
        ts = enabled_transitions(net, m)
        if not ts:
            yield [symbol(m)]
            return
        for t in ts:
            for rest in walk(fire(net, m, t)):
                yield [symbol(m), *rest]

    return {" ".join(s for s in path if s) for path in walk(Marking(net.initial_marking()))}


def test_fig1_strings_are_the_papers() -> None:
    red = reduce_concurrency(load_net_file(FIG1A))
    lang = generate_language(red)
    assert [(s.text, s.compact, s.truncated) for s in lang.strings] == [
        ("p1 ((p2 p4) || (p3 (p5 || p6))) p8", "p1 p9 p8", False),
        ("p1 ((p2 p4) || (p3 p7)) p8", "p1 p10 p8", False),
    ]
    assert [s.transitions for s in lang.strings] == [("t13", "t43"), ("t15", "t65")]
    assert {s.text for s in lang.strings} == brute_strings(red)
    # Structured form: the macro-place keeps its condition and string.
    macro = lang.strings[0].expr.items[1]
    assert isinstance(macro, Macro) and macro.condition == "e"
    assert to_data(macro)["macro"] == "p9"


@pytest.mark.parametrize("bound", [0, 1, 2, 5])
def test_cycle_bound_counts_the_turns_of_a_cycle(bound: int) -> None:
    # p1 -t1-> p2 -t2-> p1 (cycle), p2 -t3-> p3 (exit).
    doc = doc_from(
        [("p1", "t1"), ("t1", "p2"), ("p2", "t2"), ("t2", "p1"), ("p2", "t3"), ("t3", "p3")],
        {"p1": 1},
    )
    lang = generate_language(reduce_concurrency(doc), cycle_bound=bound)
    full = {s.text for s in lang.strings if not s.truncated}
    cut = [s.text for s in lang.strings if s.truncated]
    # k turns of the cycle, k = 0..bound, then the exit; one string cut at bound + 1.
    assert full == {" ".join(["p1 p2"] * (k + 1) + ["p3"]) for k in range(bound + 1)}
    assert cut == [" ".join(["p1 p2"] * (bound + 1) + ["p1"])]


def test_duplicates_of_other_branches_are_no_cycles() -> None:
    # Two routes to p4 and on to p5: the second p4 is a duplicate node, not a cycle.
    doc = doc_from(
        [
            ("p1", "ta"),
            ("ta", "p2"),
            ("p1", "tb"),
            ("tb", "p3"),
            ("p2", "tc"),
            ("tc", "p4"),
            ("p3", "td"),
            ("td", "p4"),
            ("p4", "te"),
            ("te", "p5"),
        ],
        {"p1": 1},
    )
    red = reduce_concurrency(doc)
    lang = generate_language(red, cycle_bound=0)
    assert {s.text for s in lang.strings} == {"p1 p2 p4 p5", "p1 p3 p4 p5"} == brute_strings(red)
    assert not any(s.truncated for s in lang.strings)


@settings(max_examples=40, deadline=None)
@given(data=st.data(), n=st.integers(2, 7))
def test_acyclic_languages_equal_brute_force(data: st.DataObject, n: int) -> None:
    """Random single-token DAGs with conflicts (and a resource start)."""
    arcs: list[tuple[str, str]] = [("r", "t0"), ("t0", "p0")]
    k = 1
    for i in range(n - 1):
        targets = data.draw(
            st.lists(st.integers(i + 1, n - 1), min_size=0, max_size=2, unique=True), f"out{i}"
        )
        for j in targets:
            arcs += [(f"p{i}", f"t{k}"), (f"t{k}", f"p{j}")]
            k += 1
    doc = doc_from(arcs, {"r": 1}, resources=frozenset({"r"}))
    red = reduce_concurrency(doc)
    lang = generate_language(red, cycle_bound=0)
    assert {s.text for s in lang.strings} == brute_strings(red)
    assert not any(s.truncated for s in lang.strings)
    # The resource state at the root counts as a symbol of its own (kind resource).
    assert all(s.expr.items[0] == Symbol("r", "resource") for s in lang.strings)


def test_unreduced_concurrency_is_an_error() -> None:
    doc = doc_from([("p1", "t1"), ("t1", "p3"), ("p2", "t2"), ("t2", "p4")], {"p1": 1, "p2": 1})
    with pytest.raises(NetError, match=r"marking p1:1, p2:1: primitive-task places p1, p2"):
        generate_language(reduce_concurrency(doc))


def test_bad_bounds_are_errors() -> None:
    red = reduce_concurrency(doc_from([("p1", "t1"), ("t1", "p2")], {"p1": 1}))
    with pytest.raises(NetError, match="cycle bound: must be a non-negative integer"):
        generate_language(red, cycle_bound=-1)
    with pytest.raises(NetError, match="max strings"):
        generate_language(red, max_strings=0)


def test_string_limit_is_reported() -> None:
    doc = doc_from(
        [("p1", "t1"), ("t1", "p2"), ("p2", "t2"), ("t2", "p1"), ("p2", "t3"), ("t3", "p3")],
        {"p1": 1},
    )
    lang = generate_language(reduce_concurrency(doc), cycle_bound=10, max_strings=3)
    assert lang.limit_reached and len(lang.strings) == 3


def test_text_puts_composite_parts_in_brackets() -> None:
    a, b, c = Symbol("a"), Symbol("b"), Symbol("c")
    r = Symbol("robot", "resource")
    assert text(Seq((a, Par((b, c))))) == "a (b || c)"
    assert text(Par((Seq((a, b)), c))) == "(a b) || c"
    assert text(Seq((r, a, r))) == "a"
    # A sequence that shows a single symbol needs no brackets inside a Par.
    assert text(Par((Seq((r, a)), b))) == "a || b"

"""Structured task strings: symbols, sequences, branches and macro-places.

A string of a net's task language (paper II.A and III.B) is a tree of
:class:`Symbol` (a primitive task or a resource state), :class:`Seq` (eq. (7),
one after the other), :class:`Par` (eq. (6), concurrent branches) and
:class:`Macro` (a macro-place of the reduced net standing for its bracketed
string). :mod:`backend.analysis.reduction` builds the macro bodies,
:mod:`backend.analysis.language` reads strings off the coverability tree and
:mod:`backend.analysis.cost` folds eqs. (6) and (7) over them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

SymbolKind = Literal["task", "resource"]


@dataclass(frozen=True)
class Symbol:
    """One place: a primitive task (a terminal of G) or a resource state."""

    place: str
    kind: SymbolKind = "task"


@dataclass(frozen=True)
class Seq:
    """Primitive tasks running one after the other (eq. (7))."""

    items: tuple[Node, ...]


@dataclass(frozen=True)
class Par:
    """Branches running concurrently (eq. (6))."""

    items: tuple[Node, ...]


@dataclass(frozen=True)
class Macro:
    """A macro-place of the reduced net and the string it stands for."""

    place: str
    condition: str
    body: Node


Node = Symbol | Seq | Par | Macro


def seq(*parts: Node | None) -> Node:
    """A sequence with nested sequences flattened (a branch p2 then p4 then
    p11 is one sequence of three in eq. (7)); one item stays itself."""
    items: list[Node] = []
    for part in parts:
        if part is None:
            continue
        if isinstance(part, Seq):
            items.extend(part.items)
        else:
            items.append(part)
    return items[0] if len(items) == 1 else Seq(tuple(items))


def _visible(node: Node) -> bool:
    if isinstance(node, Symbol):
        return node.kind == "task"
    if isinstance(node, Macro):
        return True
    return any(_visible(i) for i in node.items)


def _composite(node: Node, expand: bool) -> bool:
    """Whether the printed form of ``node`` has more than one visible symbol."""
    if isinstance(node, Symbol):
        return False
    if isinstance(node, Macro):
        return expand and _composite(node.body, expand)
    visible = [i for i in node.items if _visible(i)]
    return len(visible) > 1 or (len(visible) == 1 and _composite(visible[0], expand))


def text(node: Node, expand: bool = True) -> str:
    """The string over Pi^G: items of a sequence separated by spaces,
    branches by ``||``, composite parts in parentheses; resource symbols
    print as nothing. With ``expand=False`` macro-places print as their id.

    >>> body = Par((Seq((Symbol("p2"), Symbol("p4"))),
    ...             Seq((Symbol("p3"), Par((Symbol("p5"), Symbol("p6")))))))
    >>> text(body)
    '(p2 p4) || (p3 (p5 || p6))'
    >>> s = Seq((Symbol("p1"), Macro("p9", "e", body), Symbol("p8")))
    >>> text(s), text(s, expand=False)
    ('p1 ((p2 p4) || (p3 (p5 || p6))) p8', 'p1 p9 p8')
    """
    if isinstance(node, Symbol):
        return node.place if node.kind == "task" else ""
    if isinstance(node, Macro):
        return text(node.body, expand) if expand else node.place
    sep = " " if isinstance(node, Seq) else " || "
    parts = []
    for item in node.items:
        if not _visible(item):
            continue
        inner = text(item, expand)
        parts.append(f"({inner})" if _composite(item, expand) else inner)
    return sep.join(parts)


def to_data(node: Node) -> dict[str, object]:
    """A JSON-able tree of the string (for the API and the GUI)."""
    if isinstance(node, Symbol):
        return {"symbol": node.place, "kind": node.kind}
    if isinstance(node, Macro):
        return {"macro": node.place, "condition": node.condition, "body": to_data(node.body)}
    key = "seq" if isinstance(node, Seq) else "par"
    return {key: [to_data(i) for i in node.items]}

"""The structure of a P/T net: places, transitions, arcs. No tokens live here.

A marked Petri net is the five-tuple (P, T, A, w, x0) of the paper (section
II.A, after Cassandras and Lafortune 1999); this module holds (P, T, A, w) plus
the initial marking as plain data on each place, and the place role of the
robotic task model (resource, primitive task, operator control place).
Inhibitor arcs and place capacities are the usual extensions (Murata 1989,
section VII).
"""

from __future__ import annotations

from collections.abc import Mapping
from enum import StrEnum
from functools import cached_property
from typing import Annotated

from pydantic import ConfigDict, Field, model_validator
from pydantic.config import JsonDict

from backend.petri.errors import NetError
from backend.petri.frozen import FrozenModel
from backend.petri.limits import MAX_TOKENS
from backend.petri.shared_fields import share_fields_set

# Ids come from other tools too (PNML files of PIPE, WoPeD, the MCC), so the
# only rule is: non-empty, no surrounding whitespace.
ID_PATTERN = r"^\S(.*\S)?$"


ElementId = Annotated[str, Field(min_length=1, max_length=400, pattern=ID_PATTERN)]


class PlaceRole(StrEnum):
    """What a place stands for in the robotic task model (paper II.A, IV)."""

    RESOURCE = "resource"
    PRIMITIVE_TASK = "primitive_task"
    CONTROL = "control"


class ArcKind(StrEnum):
    NORMAL = "normal"
    INHIBITOR = "inhibitor"


class Place(FrozenModel):
    id: ElementId
    name: str = ""
    initial_tokens: int = Field(default=0, ge=0, le=MAX_TOKENS)
    capacity: int | None = Field(default=None, ge=1, le=MAX_TOKENS)
    role: PlaceRole = PlaceRole.RESOURCE

    @model_validator(mode="after")
    def _tokens_within_capacity(self) -> Place:
        if self.capacity is not None and self.initial_tokens > self.capacity:
            raise ValueError(
                f"place {self.id!r}: initial_tokens {self.initial_tokens} "
                f"exceeds capacity {self.capacity}"
            )
        return share_fields_set(self)


class Transition(FrozenModel):
    id: ElementId
    name: str = ""

    @model_validator(mode="after")
    def _share(self) -> Transition:
        return share_fields_set(self)


def _optional_arc_id(schema: JsonDict) -> None:
    schema["required"] = [k for k in schema.get("required", []) if k != "id"]
    schema["properties"]["id"]["description"] = (
        "optional: SOURCE->TARGET when left out (SOURCE->TARGET-o for an inhibitor arc)"
    )


class Arc(FrozenModel):
    """An arc place->transition or transition->place with weight w >= 1.

    An inhibitor arc (place->transition only) with weight w disables its
    transition while the place holds w or more tokens.
    """

    # The id may be left out (``_default_id``): the schema must not require it.
    model_config = ConfigDict(json_schema_extra=lambda s: _optional_arc_id(s))

    id: ElementId
    source: ElementId
    target: ElementId
    weight: int = Field(default=1, ge=1, le=MAX_TOKENS)
    kind: ArcKind = ArcKind.NORMAL

    @model_validator(mode="after")
    def _share(self) -> Arc:
        return share_fields_set(self)

    @model_validator(mode="before")
    @classmethod
    def _default_id(cls, data: object) -> object:
        if isinstance(data, dict) and not data.get("id") and "source" in data and "target" in data:
            inhibitor = data.get("kind") in ("inhibitor", ArcKind.INHIBITOR)
            data = {
                **data,
                "id": f"{data['source']}->{data['target']}" + ("-o" if inhibitor else ""),
            }
        return data


class PetriNet(FrozenModel):
    """P, T and the weighted arcs A, w; validated so that every arc joins a
    place and a transition that exist, and ids are unique across nodes."""

    places: tuple[Place, ...] = ()
    transitions: tuple[Transition, ...] = ()
    arcs: tuple[Arc, ...] = ()

    @model_validator(mode="after")
    def _check_structure(self) -> PetriNet:
        check_structure(self)
        return self

    @cached_property
    def _index(self) -> _NetIndex:
        return _NetIndex(self)

    def model_copy(
        self, *, update: Mapping[str, object] | None = None, deep: bool = False
    ) -> PetriNet:
        """Copy without the lookup tables, which ``update`` may have made stale."""
        copy = super().model_copy(update=update, deep=deep)
        copy.__dict__.pop("_index", None)
        return copy

    def place(self, place_id: str) -> Place:
        try:
            return self._index.places[place_id]
        except KeyError:
            raise NetError(place_id, "no such place") from None

    def transition(self, transition_id: str) -> Transition:
        try:
            return self._index.transitions[transition_id]
        except KeyError:
            raise NetError(transition_id, "no such transition") from None

    @property
    def place_ids(self) -> tuple[str, ...]:
        return tuple(p.id for p in self.places)

    @property
    def transition_ids(self) -> tuple[str, ...]:
        return tuple(t.id for t in self.transitions)

    def initial_marking(self) -> dict[str, int]:
        return {p.id: p.initial_tokens for p in self.places}

    def preset(self, transition_id: str) -> dict[str, int]:
        """Input places of a transition with their (normal) arc weights."""
        return dict(self._index.preset.get(transition_id, {}))

    def postset(self, transition_id: str) -> dict[str, int]:
        return dict(self._index.postset.get(transition_id, {}))

    def inhibitors(self, transition_id: str) -> dict[str, int]:
        return dict(self._index.inhibitors.get(transition_id, {}))

    def output_transitions(self, place_id: str) -> tuple[str, ...]:
        return self._index.outputs.get(place_id, ())


class _NetIndex:
    """Lookup tables of a (frozen) net, built once on first use."""

    def __init__(self, net: PetriNet) -> None:
        self.places = {p.id: p for p in net.places}
        self.transitions = {t.id: t for t in net.transitions}
        self.preset: dict[str, dict[str, int]] = {}
        self.postset: dict[str, dict[str, int]] = {}
        self.inhibitors: dict[str, dict[str, int]] = {}
        outputs: dict[str, list[str]] = {}
        for a in net.arcs:
            if a.source in self.places:
                table = self.inhibitors if a.kind is ArcKind.INHIBITOR else self.preset
                table.setdefault(a.target, {})[a.source] = a.weight
                if a.kind is ArcKind.NORMAL:
                    outputs.setdefault(a.source, []).append(a.target)
            else:
                self.postset.setdefault(a.source, {})[a.target] = a.weight
        self.outputs = {p: tuple(ts) for p, ts in outputs.items()}


def check_structure(net: PetriNet) -> None:
    """Raise :class:`NetError` naming the first structural problem found."""
    kinds: dict[str, str] = {}
    for p in net.places:
        if p.id in kinds:
            raise NetError(p.id, "duplicate id")
        kinds[p.id] = "place"
    for t in net.transitions:
        if t.id in kinds:
            raise NetError(t.id, f"duplicate id (already used by a {kinds[t.id]})")
        kinds[t.id] = "transition"
    seen_arcs: set[tuple[str, str, ArcKind]] = set()
    arc_ids: set[str] = set()
    for a in net.arcs:
        label = a.id
        if label in arc_ids:
            raise NetError(f"arc {label}", "duplicate arc id")
        arc_ids.add(label)
        src, dst = kinds.get(a.source), kinds.get(a.target)
        if src is None:
            raise NetError(f"arc {label}", f"source {a.source!r} does not exist")
        if dst is None:
            raise NetError(f"arc {label}", f"target {a.target!r} does not exist")
        if src == dst:
            raise NetError(
                f"arc {label}", f"joins two {src}s; arcs must join a place and a transition"
            )
        if a.kind is ArcKind.INHIBITOR and src != "place":
            raise NetError(f"arc {label}", "an inhibitor arc must go from a place to a transition")
        key = (a.source, a.target, a.kind)
        if key in seen_arcs:
            raise NetError(
                f"arc {label}", "parallel arc: the same source, target and kind appear twice"
            )
        seen_arcs.add(key)

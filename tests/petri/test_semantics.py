"""The firing rule: the name-keyed reference and the compiled vector form agree."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.petri import (
    OMEGA,
    Arc,
    CompiledNet,
    Marking,
    NotEnabled,
    PetriNet,
    Place,
    Transition,
    enabled_transitions,
    fire,
)


@st.composite
def small_nets(draw) -> PetriNet:
    n_p = draw(st.integers(1, 4))
    n_t = draw(st.integers(1, 4))
    places = [
        Place(
            id=f"p{i}",
            initial_tokens=(m := draw(st.integers(0, 3))),
            capacity=draw(st.one_of(st.none(), st.integers(max(m, 1), 4))),
        )
        for i in range(n_p)
    ]
    arcs = []
    for j in range(n_t):
        for i in range(n_p):
            kind = draw(st.sampled_from(["none", "in", "out", "both", "inhibitor"]))
            w = draw(st.integers(1, 2))
            if kind in ("in", "both"):
                arcs.append(Arc(source=f"p{i}", target=f"t{j}", weight=w))
            if kind in ("out", "both"):
                arcs.append(Arc(source=f"t{j}", target=f"p{i}", weight=draw(st.integers(1, 2))))
            if kind == "inhibitor":
                arcs.append(Arc(source=f"p{i}", target=f"t{j}", weight=w, kind="inhibitor"))
    return PetriNet(
        places=places, transitions=[Transition(id=f"t{j}") for j in range(n_t)], arcs=arcs
    )


@settings(max_examples=200, deadline=None)
@given(small_nets(), st.lists(st.integers(0, 3), max_size=12))
def test_reference_and_compiled_firing_rules_agree(net: PetriNet, choices: list[int]) -> None:
    cn = CompiledNet.from_net(net)
    m = Marking(net.initial_marking())
    v = cn.m0.copy()
    for c in choices:
        enabled = enabled_transitions(net, m)
        mask = cn.enabled_mask(v)
        assert [cn.transition_ids[j] for j in np.flatnonzero(mask)] == enabled
        if not enabled:
            break
        t = enabled[c % len(enabled)]
        m = fire(net, m, t)
        v = cn.fire(v, cn.transition_index[t])
        assert cn.marking_from_vector(v) == m
        assert (v >= 0).all()
        caps = cn.capacity
        assert ((caps < 0) | (v <= caps)).all()
    # the batched form agrees with the single form
    batch = np.stack([cn.m0, v])
    assert (cn.enabled_mask(batch) == np.stack([cn.enabled_mask(cn.m0), cn.enabled_mask(v)])).all()


def _chain() -> PetriNet:
    return PetriNet(
        places=[Place(id="a", initial_tokens=2), Place(id="b", capacity=1), Place(id="c")],
        transitions=[Transition(id="t"), Transition(id="u")],
        arcs=[
            Arc(source="a", target="t", weight=2),
            Arc(source="t", target="b"),
            Arc(source="c", target="u", kind="inhibitor"),
            Arc(source="b", target="u"),
            Arc(source="u", target="c", weight=3),
        ],
    )


def test_fire_follows_the_weights_and_returns_a_new_marking() -> None:
    net = _chain()
    m0 = Marking(net.initial_marking())
    m1 = fire(net, m0, "t")
    assert m0 == Marking({"a": 2})  # unchanged: markings are values
    assert m1 == Marking({"b": 1})
    assert fire(net, m1, "u") == Marking({"c": 3})


def test_not_enabled_says_why() -> None:
    net = _chain()
    with pytest.raises(NotEnabled, match="place 'b' holds 0 token"):
        fire(net, Marking(net.initial_marking()), "u")
    with pytest.raises(NotEnabled, match="inhibitor place 'c'"):
        fire(net, Marking({"b": 1, "c": 1}), "u")
    with pytest.raises(NotEnabled, match="exceed its capacity 1"):
        fire(net, Marking({"a": 2, "b": 1}), "t")


def test_markings_are_values_that_hash_on_every_count() -> None:
    assert Marking({"p": 1}) != Marking({"p": 2})
    assert hash(Marking({"p": 1, "q": 0})) == hash(Marking({"p": 1}))
    assert len({Marking({"p": 1}), Marking({"p": 2}), Marking({"p": 1})}) == 2
    assert Marking({"p": OMEGA}).covers(Marking({"p": 7, "q": 0}))
    assert not Marking({"p": 3}).covers(Marking({"p": 4}))
    with pytest.raises(ValueError, match="negative token count"):
        Marking({"p": -1})
    with pytest.raises(TypeError, match="must be an int"):
        Marking({"p": 1.5})


def test_state_equation_on_the_incidence_matrix() -> None:
    net = _chain()
    cn = CompiledNet.from_net(net)
    sigma = np.zeros(cn.n_transitions, dtype=np.int64)
    sigma[cn.transition_index["t"]] = 1
    sigma[cn.transition_index["u"]] = 1
    end = cn.m0 + cn.incidence @ sigma
    assert cn.marking_from_vector(end) == Marking({"c": 3})


def test_lookup_tables_follow_a_copy_with_changes() -> None:
    net = _chain()
    assert net.preset("t") == {"a": 2}
    changed = net.model_copy(update={"arcs": (Arc(source="a", target="t", weight=1),)})
    assert changed.preset("t") == {"a": 1}
    assert net.preset("t") == {"a": 2}

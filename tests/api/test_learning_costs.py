"""The service's learners follow the net's costs: a learner saved before the
costs of its actions were edited learned eq. (9) with the old C_i and rho =
1 / max C, so it is started afresh rather than kept beside a view whose J
uses the new figures (``NetLearners``, backend/services/learning_policy.py)."""

from __future__ import annotations

import random
from typing import Any

import pytest

from backend.learning import Status
from backend.petri.document import NetDocument, document_from_dict
from backend.services.learning_policy import NetLearners


def doc(cost_b: float) -> NetDocument:
    return document_from_dict(
        {
            "net": {
                "places": [{"id": "g", "role": "primitive_task", "initial_tokens": 1}],
                "transitions": [{"id": "t"}],
                "arcs": [{"source": "g", "target": "t"}],
            },
            "interpretation": {
                "primitive_tasks": [
                    {
                        "place": "g",
                        "actions": [
                            {"name": "a", "reliability": 0.5, "cost": 1.0},
                            {"name": "b", "reliability": 0.9, "cost": cost_b},
                        ],
                    }
                ]
            },
        }
    )


def trained(cost_b: float) -> dict[str, Any]:
    nl = NetLearners("n", doc(cost_b))
    rng = random.Random(7)
    for _ in range(20):
        nl.learners["g"].update("a" if rng.random() < 0.5 else "b", Status.SUCCESS)
    return {"g": nl.learners["g"].to_dict()}


def test_a_state_with_the_same_costs_is_resumed() -> None:
    stored = trained(4.0)
    nl = NetLearners("n", doc(4.0), stored)
    assert nl.learners["g"].to_dict() == stored["g"]
    assert nl.matches(doc(4.0))


def test_a_state_learned_with_other_costs_starts_afresh() -> None:
    stored = trained(4.0)
    nl = NetLearners("n", doc(2.0), stored)  # b: 4 -> 2, so rho 1/4 -> 1/2
    fresh = nl.learners["g"]
    assert fresh.steps == 0 and list(fresh.costs) == [1.0, 2.0]
    assert fresh.rho == pytest.approx(0.5)
    view = nl.public().tasks["g"].actions
    # J_hat = 1 - R_hat + rho C with the fresh R_hat = 1: rho C of the new figures
    assert [a.J_hat for a in view] == pytest.approx([0.5 * 1.0, 0.5 * 2.0])
    # and learners built for the old costs no longer match the edited net
    assert not NetLearners("n", doc(4.0), stored).matches(doc(2.0))

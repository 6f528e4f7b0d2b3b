"""``rtm run``'s policy set-up: the learners from an rtm-learning-state file
or from the service's learning view are the same learners, saved back in
the rtm-learning-state format; the fixed policies need no state."""

from __future__ import annotations

import argparse
import json
import random
from pathlib import Path

import pytest

from backend.commands._common import UsageError
from backend.commands.run_policy import RunPolicy
from backend.learning.automaton import LearningState
from backend.petri.io import load_net_file
from backend.services.learning_policy import NetLearners

PUMA = Path(__file__).resolve().parents[2] / "nets" / "examples" / "puma_pick_and_place.json"


def _args(**kw: object) -> argparse.Namespace:
    return argparse.Namespace(**{"policy": "learned", "exploration": 1.0, "state": None, **kw})


def _trained() -> NetLearners:
    """The service's learners of the Puma net after some outcomes (eqs. 8-10)."""
    doc = load_net_file(PUMA)
    net = NetLearners("puma", doc)
    rng = random.Random(7)
    locate = net.learners["locate"]
    for _ in range(12):
        action = locate.draw(rng).action
        locate.update(action, "success" if rng.random() < 0.8 else "failure")
    return net


def test_the_service_learning_view_loads_as_the_same_learners(tmp_path: Path) -> None:
    service = _trained()
    view = tmp_path / "view.json"
    view.write_text(service.public().model_dump_json(), encoding="utf-8")
    policy = RunPolicy(_args(state=str(view)), load_net_file(PUMA))
    assert policy.learners is not None
    assert {t: a.to_dict() for t, a in policy.learners.learners.items()} == {
        t: a.to_dict() for t, a in service.learners.items()
    }
    # saved back as an rtm-learning-state file, which rtm learn and evaluate read
    assert policy.save() == str(view)
    state = LearningState.from_dict(json.loads(view.read_text(encoding="utf-8")))
    assert state.learners["locate"].to_dict() == service.learners["locate"].to_dict()
    again = RunPolicy(_args(state=str(view)), load_net_file(PUMA))
    assert again.learners is not None
    assert again.learners.learners["locate"].to_dict() == service.learners["locate"].to_dict()


def test_a_missing_state_file_starts_afresh_and_fixed_policies_need_none(tmp_path: Path) -> None:
    fresh = RunPolicy(_args(state=str(tmp_path / "new.json")), load_net_file(PUMA))
    assert fresh.learners is not None and fresh.learners.learners["locate"].steps == 0
    assert RunPolicy(_args(policy="first"), load_net_file(PUMA)).learners is None
    broken = tmp_path / "broken.json"
    broken.write_text('{"rho": 0.1, "tasks": {"locate": {}}}', encoding="utf-8")
    with pytest.raises(UsageError, match="not a learning view"):
        RunPolicy(_args(state=str(broken)), load_net_file(PUMA))

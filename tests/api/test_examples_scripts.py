"""The httpx example scripts of examples/ run end to end against a real
``rtm serve``; what they print is checked against the service and against
independent recomputations (state equation, eqs. 8-10)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import httpx
import pytest

from backend import launch
from backend.learning import ActionLearner
from tests.conftest import example_doc, local_serve, run_example


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[launch.Service]:
    with local_serve(tmp_path_factory.mktemp("examples"), "") as srv:  # no local processes
        yield srv


def _script(server: launch.Service, name: str, *args: str) -> dict[str, Any]:
    out = run_example(name, "--json", *args, url=server.url, timeout=120)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_run_net(server: launch.Service) -> None:
    result = _script(server, "run_net.py")
    assert result["state"] == "finished" and result["reason"] == "goal"
    assert result["fired"] == ["t_start", "t_located", "t_grasped"]
    assert [a for a, _ in result["actions"]] == ["locate_blob", "grasp_object"]
    view = httpx.get(f"{server.url}/api/runs/{result['run_id']}").json()
    assert view["marking"] == result["marking"] == {"done": 1}
    assert view["last_seq"] == result["last_seq"]


def test_step_by_step(server: launch.Service) -> None:
    result = _script(server, "step_by_step.py")
    assert result["state"] == "finished"
    assert result["markings"][0] == {"m1": 1}
    assert result["markings"][1] == {"m1": 1, "step": 1}  # paused: the token waits
    assert result["markings"][-1] == {"p3": 1}
    # the replayed marking after every record, recomputed here from the arcs
    doc = example_doc("exec/stepped.json")
    records = httpx.get(f"{server.url}/api/runs/{result['run_id']}/records").json()
    m: dict[str, int] = {}
    for rec, step in zip(records, result["replay"], strict=True):
        if rec["type"] == "run_started":
            m = dict(rec["marking"])
        elif rec["type"] == "token_changed":
            m[rec["place"]] = m.get(rec["place"], 0) + rec["delta"]
        elif rec["type"] == "fired":
            for a in doc["net"]["arcs"]:
                if a["target"] == rec["transition"]:
                    m[a["source"]] -= 1
                if a["source"] == rec["transition"]:
                    m[a["target"]] = m.get(a["target"], 0) + 1
        assert step["marking"] == {p: n for p, n in m.items() if n}, rec


def test_learn_by_running(server: launch.Service) -> None:
    result = _script(server, "learn_by_running.py", "--runs", "25")
    ref = ActionLearner("grasp", ["grasp_rough", "grasp_fine"], [1.0, 1.5], 1 / 1.5)
    for action, status in result["outcomes"]:
        ref.update(action, status)
    got = result["task"]
    assert result["rho"] == pytest.approx(1 / 1.5)
    assert [a["probability"] for a in got["actions"]] == pytest.approx(list(ref.probabilities))
    assert [a["trials"] for a in got["actions"]] == list(ref.trials)
    assert got["steps"] == 25 and got["best"] == ref.best_action()

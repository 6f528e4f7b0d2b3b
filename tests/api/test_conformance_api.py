"""Conformance through the API and ``rtm conformance``: rtm's own runs replay
with fitness 1, a log edited to skip a firing does not (and names its
places), and a log simulated by pm4py from the same net replays too; every
fitness is checked against pm4py's token-based replay (an independent
implementation) on a pm4py net built here from the net document."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import httpx
import pytest

from backend.cli import main
from tests.export.helpers import EXEC, finished_run, read_xes_pm4py, reliable_pick_place

pytestmark = pytest.mark.anyio


def pm4py_net(doc: dict[str, Any]) -> tuple[Any, Any, Any]:
    """The P/T structure of ``doc`` as a pm4py accepting Petri net (labels = ids)."""
    from pm4py.objects.petri_net.obj import Marking, PetriNet
    from pm4py.objects.petri_net.utils import petri_utils

    net = PetriNet(doc.get("name", "net"))
    places = {p["id"]: PetriNet.Place(p["id"]) for p in doc["net"]["places"]}
    trans = {t["id"]: PetriNet.Transition(t["id"], t["id"]) for t in doc["net"]["transitions"]}
    for p in places.values():
        net.places.add(p)
    for t in trans.values():
        net.transitions.add(t)
    nodes = {**places, **trans}
    for a in doc["net"]["arcs"]:
        petri_utils.add_arc_from_to(
            nodes[a["source"]], nodes[a["target"]], net, weight=a.get("weight", 1)
        )
    im = Marking(
        {
            places[p["id"]]: p["initial_tokens"]
            for p in doc["net"]["places"]
            if p.get("initial_tokens")
        }
    )
    fm = Marking({places[p]: n for p, n in doc["interpretation"]["goal_marking"].items()})
    return net, im, fm


def pm4py_fitness(doc: dict[str, Any], xes: Path) -> tuple[float, list[float]]:
    """pm4py's token-based replay of the firing events of an XES log."""
    import pm4py

    log = read_xes_pm4py(xes)
    transitions = {t["id"] for t in doc["net"]["transitions"]}
    for trace in log:  # rtm's logs hold actions too: replay only the firings
        trace._list = [e for e in trace if e["concept:name"] in transitions]
    net, im, fm = pm4py_net(doc)
    diag = pm4py.conformance_diagnostics_token_based_replay(log, net, im, fm)
    total = pm4py.fitness_token_based_replay(log, net, im, fm)
    return total["log_fitness"], [d["trace_fitness"] for d in diag]


async def test_rtm_runs_replay_with_fitness_one(client: httpx.AsyncClient, tmp_path: Path) -> None:
    doc = reliable_pick_place()
    net = (await client.post("/api/nets", json=doc)).json()
    runs = [await finished_run(client, net["id"], seed=s) for s in range(3)]
    r = await client.post(f"/api/nets/{net['id']}/analysis/conformance", json={})
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["fitness"] == 1.0 and out["fitting_traces"] == 3 == out["traces"]
    assert [t["name"] for t in out["per_trace"]] == runs
    assert out["final_marking"] == {"done": 1} and out["failing_places"] == []
    xes = await client.get(f"/api/nets/{net['id']}/runs/export")
    path = tmp_path / "runs.xes"
    path.write_bytes(xes.content)
    log_fitness, per_trace = pm4py_fitness(doc, path)
    assert log_fitness == pytest.approx(1.0) and per_trace == [pytest.approx(1.0)] * 3
    r = await client.post(f"/api/nets/{net['id']}/analysis/conformance", json={"xes": xes.text})
    assert r.json()["fitness"] == 1.0


async def test_a_log_that_skips_a_firing_names_the_failing_place(
    client: httpx.AsyncClient, tmp_path: Path
) -> None:
    doc = reliable_pick_place()
    net = (await client.post("/api/nets", json=doc)).json()
    run_id = await finished_run(client, net["id"], seed=1)
    xes = (await client.get(f"/api/runs/{run_id}/export")).text
    # drop the firing of t_located: grasp's token is then missing, locate's left
    edited, n = re.subn(r'    <event><string key="concept:name" value="t_located"/>.*\n', "", xes)
    assert n == 1
    r = await client.post(f"/api/nets/{net['id']}/analysis/conformance", json={"xes": edited})
    out = r.json()
    assert r.status_code == 200, out
    assert out["fitness"] < 1.0 and out["fitting_traces"] == 0
    assert out["missing_by_place"] == {"grasp": 1} and out["remaining_by_place"] == {"locate": 1}
    assert set(out["failing_places"]) == {"grasp", "locate"}
    assert set(out["failing_transitions"]) <= {"t_grasped", "t_grasp_error"}
    path = tmp_path / "edited.xes"
    path.write_text(edited, encoding="utf-8")
    log_fitness, per_trace = pm4py_fitness(doc, path)
    assert out["fitness"] == pytest.approx(log_fitness)
    assert out["per_trace"][0]["fitness"] == pytest.approx(per_trace[0])


async def test_a_pm4py_simulated_log_of_the_same_net_replays(
    client: httpx.AsyncClient, tmp_path: Path
) -> None:
    import pm4py

    doc = reliable_pick_place()
    net = (await client.post("/api/nets", json=doc)).json()
    pn, im, fm = pm4py_net(doc)
    log = pm4py.play_out(pn, im, fm, parameters={"noTraces": 20})
    path = tmp_path / "sim.xes"
    pm4py.write_xes(log, str(path))
    r = await client.post(
        f"/api/nets/{net['id']}/analysis/conformance",
        json={"xes": path.read_text(encoding="utf-8")},
    )
    out = r.json()
    assert r.status_code == 200, out
    assert out["traces"] == len(log) > 1
    log_fitness, per_trace = pm4py_fitness(doc, path)
    assert out["fitness"] == pytest.approx(log_fitness)
    assert [t["fitness"] for t in out["per_trace"]] == pytest.approx(per_trace)


async def test_conformance_refuses_bad_input_by_name(client: httpx.AsyncClient) -> None:
    url = "/api/nets/fig1a/analysis/conformance"
    r = await client.post(url, json={"xes": "<log><trace>"})
    assert r.status_code == 422 and "XES log" in r.json()["error"]["message"]
    r = await client.post(url, json={"xes": "<log/>", "final_marking": {"nope": 1}})
    assert r.status_code == 422 and "final_marking.nope" in r.text
    r = await client.post(url, json={"run_ids": ["missing"]})
    assert r.status_code == 404
    r = await client.post("/api/nets/nope/analysis/conformance", json={})
    assert r.status_code == 404


def test_rtm_conformance_on_a_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import pm4py

    doc = json.loads((EXEC / "pick_place.json").read_text(encoding="utf-8"))
    pn, im, fm = pm4py_net(doc)
    log = pm4py.play_out(pn, im, fm, parameters={"noTraces": 5})
    path = tmp_path / "sim.xes"
    pm4py.write_xes(log, str(path))
    assert main(["conformance", str(EXEC / "pick_place.json"), str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["fitness"] == 1.0 and out["traces"] == 5
    assert main(["conformance", str(EXEC / "pick_place.json"), str(path)]) == 0
    assert capsys.readouterr().out.startswith("fitness 1.000000 over 5 trace(s), 5 fitting")
    bad = tmp_path / "bad.xes"
    bad.write_text("<log><trace>", encoding="utf-8")
    assert main(["conformance", str(EXEC / "pick_place.json"), str(bad)]) == 2
    assert "not well-formed XML" in capsys.readouterr().err
    assert (
        main(["conformance", str(EXEC / "pick_place.json"), str(path), "--final-marking", "[1]"])
        == 2
    )
    assert "--final-marking" in capsys.readouterr().err

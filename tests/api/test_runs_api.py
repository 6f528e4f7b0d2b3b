"""Runs through the REST API (httpx against the ASGI app): lifecycle, operator
control, breakpoints, paged records, replayed markings checked against an
independent state-equation replay written here, interrupted runs resumed
from the store, and learning shared by the runs of a net."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import httpx
import pytest

from backend.api.app import create_app
from backend.learning import ActionLearner
from backend.services import Services, Settings
from tests.conftest import await_records, await_run, example_doc, free_port, net_doc, post_run, task

pytestmark = pytest.mark.anyio

ROOT = Path(__file__).resolve().parents[2]
EXEC = ROOT / "nets" / "examples" / "exec"


CHOICE = net_doc(
    "ready>t_go>work>t_ok>done work>t_fail>failed",
    name="two grasps",
    marking={"ready": 1},
    tasks=[
        task(
            "work",
            ("grasp_rough", 0.3, 1.0),
            ("grasp_fine", 0.95, 2.0),
            ok=["t_ok"],
            fail=["t_fail"],
        )
    ],
)


def _replay(doc: dict[str, Any], records: list[dict[str, Any]]) -> dict[int, dict[str, int]]:
    """Marking after every record, by the state equation on the arcs (a second
    method, independent of backend.executor.replay)."""
    pre: dict[str, dict[str, int]] = {}
    post: dict[str, dict[str, int]] = {}
    for a in doc["net"]["arcs"]:
        if a.get("kind", "normal") != "normal":
            continue
        w = int(a.get("weight", 1))
        if a["target"] in {t["id"] for t in doc["net"]["transitions"]}:
            pre.setdefault(a["target"], {})[a["source"]] = w
        else:
            post.setdefault(a["source"], {})[a["target"]] = w
    m: dict[str, int] = {}
    out = {}
    for r in records:
        if r["type"] == "run_started":
            m = dict(r["marking"])
        elif r["type"] == "fired":
            for p, w in pre.get(r["transition"], {}).items():
                m[p] = m.get(p, 0) - w
            for p, w in post.get(r["transition"], {}).items():
                m[p] = m.get(p, 0) + w
        elif r["type"] == "token_changed":
            m[r["place"]] = m.get(r["place"], 0) + r["delta"]
        assert min(m.values(), default=0) >= 0
        out[r["seq"]] = {p: n for p, n in m.items() if n}
    return out


async def test_a_run_goes_to_its_goal_and_its_records_replay(client: httpx.AsyncClient) -> None:
    doc = example_doc("exec/pick_place.json")
    run_id = await post_run(client, doc, time_scale=0.0)
    created = (await client.get(f"/api/runs/{run_id}")).json()
    assert created["state"] == "created" and created["marking"] == {"ready": 1}
    assert created["enabled"] == ["t_start"] and created["last_seq"] == 0
    assert (await client.post(f"/api/runs/{run_id}/start")).status_code == 200
    view = await await_run(client, run_id, {"finished"})
    assert view["marking"] == {"done": 1} and view["running"] == []

    records = (await client.get(f"/api/runs/{run_id}/records")).json()
    assert [r["seq"] for r in records] == list(range(1, len(records) + 1))
    assert view["last_seq"] == records[-1]["seq"]
    assert records[0]["type"] == "run_started" and records[-1]["type"] == "run_finished"
    assert records[-1]["reason"] == "goal"
    fired = [r["transition"] for r in records if r["type"] == "fired"]
    assert fired == ["t_start", "t_located", "t_grasped"]

    # paging: after/limit pages concatenate to the whole stream
    paged, after = [], 0
    while True:
        page = (await client.get(f"/api/runs/{run_id}/records?after={after}&limit=5")).json()
        if not page:
            break
        assert len(page) <= 5
        paged += page
        after = page[-1]["seq"]
    assert paged == records
    assert (await client.get(f"/api/runs/{run_id}/records?after=7")).json() == records[7:]

    # the marking at step k equals an independent replay of the records
    expected = _replay(doc, records)
    for seq, marking in expected.items():
        got = (await client.get(f"/api/runs/{run_id}/marking?seq={seq}")).json()
        assert got["marking"] == marking, seq
    assert expected[records[-1]["seq"]] == view["marking"] == records[-1]["marking"]
    r = await client.get(f"/api/runs/{run_id}/marking?seq={len(records) + 1}")
    assert r.status_code == 422 and "no such step" in r.json()["error"]["message"]

    listed = (await client.get("/api/runs")).json()
    assert run_id in {r["id"] for r in listed}
    # a finished run cannot start again
    r = await client.post(f"/api/runs/{run_id}/start")
    assert r.status_code == 409 and "finished" in r.json()["error"]["message"]


async def test_operator_step_tokens_pause_resume_stop(client: httpx.AsyncClient) -> None:
    run_id = await post_run(client, example_doc("exec/stepped.json"))
    assert (await client.post(f"/api/runs/{run_id}/step")).status_code == 409  # not started
    view = (await client.post(f"/api/runs/{run_id}/start")).json()
    assert view["state"] == "running" and view["marking"] == {"p0": 1}

    view = (await client.post(f"/api/runs/{run_id}/step")).json()
    assert view["marking"] == {"m1": 1}
    # the control place by the tokens endpoint, with the operator's reason
    r = await client.post(
        f"/api/runs/{run_id}/tokens", json={"place": "step", "delta": 1, "reason": "manual go"}
    )
    assert r.status_code == 200
    view = await await_run(client, run_id, {"running"})
    # m1's simulated action finishes at once, so t1 fired
    assert view["marking"] == {"m2": 1}

    r = await client.post(
        f"/api/runs/{run_id}/tokens", json={"place": "step", "delta": -1, "reason": "x"}
    )
    assert r.status_code == 409 and r.json()["error"]["element"] == "place step"
    r = await client.post(
        f"/api/runs/{run_id}/tokens", json={"place": "p3", "delta": 1, "reason": "cheat"}
    )
    assert r.status_code == 409 and "not a control place" in r.json()["error"]["message"]
    r = await client.post(
        f"/api/runs/{run_id}/tokens", json={"place": "nowhere", "delta": 1, "reason": "x"}
    )
    assert r.status_code == 409 and r.json()["error"]["element"] == "place nowhere"
    r = await client.post(
        f"/api/runs/{run_id}/tokens", json={"place": "step", "delta": 0, "reason": "x"}
    )
    assert r.status_code == 422 and r.json()["error"]["element"] == "delta"

    view = (await client.post(f"/api/runs/{run_id}/pause", json={"reason": "look"})).json()
    assert view["state"] == "paused"
    view = (await client.post(f"/api/runs/{run_id}/step")).json()
    assert view["marking"] == {"m2": 1, "step": 1}  # paused: the token waits
    view = (await client.post(f"/api/runs/{run_id}/resume")).json()
    assert view["state"] == "finished" and view["marking"] == {"p3": 1}  # goal

    records = (await client.get(f"/api/runs/{run_id}/records")).json()
    changes = [(r["place"], r["delta"], r["why"]) for r in records if r["type"] == "token_changed"]
    assert changes == [("step", 1, "step"), ("step", 1, "manual go"), ("step", 1, "step")]
    assert [r["why"] for r in records if r["type"] == "paused"] == ["look"]
    assert records[-1] == {**records[-1], "type": "run_finished", "reason": "goal"}

    other = await post_run(client, example_doc("exec/stepped.json"))
    await client.post(f"/api/runs/{other}/start")
    view = (await client.post(f"/api/runs/{other}/stop", json={"reason": "enough"})).json()
    assert view["state"] == "stopped"
    stops = [r for r in (await client.get(f"/api/runs/{other}/records")).json()]
    assert [r["why"] for r in stops if r["type"] == "stopped"] == ["enough"]
    assert (await client.post(f"/api/runs/{other}/resume")).status_code == 409


async def test_breakpoint_pauses_before_the_transition(client: httpx.AsyncClient) -> None:
    run_id = await post_run(client, example_doc("exec/pick_place.json"), time_scale=0.0)
    r = await client.post(f"/api/runs/{run_id}/breakpoints", json={"element": "t_grasped"})
    assert r.status_code == 200 and r.json()["breakpoints"]["transitions"] == ["t_grasped"]
    r = await client.post(f"/api/runs/{run_id}/breakpoints", json={"element": "zzz"})
    assert r.status_code == 422 and r.json()["error"]["element"] == "element zzz"
    await client.post(f"/api/runs/{run_id}/start")
    view = await await_run(client, run_id, {"paused"})
    assert view["marking"] == {"grasp": 1}
    records = (await client.get(f"/api/runs/{run_id}/records")).json()
    assert records[-2]["type"] == "breakpoint_hit" and records[-2]["transition"] == "t_grasped"
    await client.post(
        f"/api/runs/{run_id}/breakpoints", json={"element": "t_grasped", "enabled": False}
    )
    view = (await client.post(f"/api/runs/{run_id}/resume")).json()
    view = await await_run(client, run_id, {"finished"})
    assert view["marking"] == {"done": 1}


async def test_unknown_run_and_bad_bodies(client: httpx.AsyncClient) -> None:
    r = await client.get("/api/runs/nope")
    assert r.status_code == 404 and r.json()["error"]["element"] == "run nope"
    r = await client.post("/api/runs", json={"net_id": "nope"})
    assert r.status_code == 404 and r.json()["error"]["element"] == "net nope"
    r = await client.post("/api/runs", json={"net_id": "mutex", "seed": -1})
    assert r.status_code == 422 and r.json()["error"]["element"] == "body.seed"
    r = await client.post("/api/runs", json={"net_id": "mutex", "colour": "red"})
    assert r.status_code == 422 and r.json()["error"]["element"] == "body.colour"
    r = await client.post(
        "/api/runs", content=b"{not json", headers={"content-type": "application/json"}
    )
    assert r.status_code == 422
    # a real non-exclusive conflict: refused, naming the pair
    r = await client.post("/api/runs", json={"net_id": "mutex", "backend": "simulated"})
    assert r.status_code == 422
    assert r.json()["error"]["element"] == "transitions enter1, enter2"
    # Fig. 1 a)'s join p4 (t4, t6) is no choice: never enabled together.
    # Its actions have no task server: refused at creation, the way out named.
    r = await client.post("/api/runs", json={"net_id": "fig1a"})
    assert r.status_code == 422
    assert "no task server" in r.json()["error"]["message"]
    assert "simulated" in r.json()["error"]["message"]
    r = await client.post("/api/runs", json={"net_id": "fig1a", "backend": "simulated"})
    assert r.status_code == 201, r.text
    assert r.json()["options"]["accept_priority"] is False


async def test_learning_is_shared_by_runs_and_equals_eqs_8_to_10_on_the_records(
    client: httpx.AsyncClient, services: Services, tmp_path: Path
) -> None:
    net_id = (await client.post("/api/nets", json=CHOICE)).json()["id"]
    records: list[dict[str, Any]] = []
    for seed in range(40):
        r = await client.post(
            "/api/runs", json={"net_id": net_id, "backend": "simulated", "seed": seed}
        )
        run_id = r.json()["id"]
        await client.post(f"/api/runs/{run_id}/start")
        await await_run(client, run_id, {"finished"})
        records += [
            rec
            for rec in (await client.get(f"/api/runs/{run_id}/records")).json()
            if rec["type"] in ("dispatched", "action_finished")
        ]
    finished = [rec for rec in records if rec["type"] == "action_finished"]
    assert len(finished) == 40
    # second method: feed the recorded outcomes, in order, to a fresh learner;
    # every dispatch says how it was drawn, with p and lambda as they were then
    rho = 1.0 / 2.0  # 1 / max C (paper III.A)
    ref = ActionLearner("work", ["grasp_rough", "grasp_fine"], [1.0, 2.0], rho)
    draws = {"exploration": 0, "probability": 0}
    for rec in records:
        if rec["type"] == "action_finished":
            ref.update(rec["action"], rec["status"])
            continue
        sel = rec["selection"]
        assert sel["policy"] == "learned"
        assert sel["steps"] == ref.steps
        assert sel["epsilon"] == ref.exploration_rate()
        assert list(sel["probabilities"].values()) == list(ref.probabilities)
        assert list(sel["estimates"].values()) == list(ref.estimates)
        assert list(sel["target"].values()) == list(ref.reinforcement())
        assert list(sel["sampled"].values()) == list(ref.selection_probabilities())
        assert rec["action"] in sel["reason"]
        draws[sel["draw"]] += 1
    assert draws["exploration"] >= 1 and draws["probability"] >= 1
    got = (await client.get(f"/api/nets/{net_id}/learning")).json()
    assert got["rho"] == rho
    task = got["tasks"]["work"]
    assert task["steps"] == 40
    assert [a["probability"] for a in task["actions"]] == list(ref.probabilities)
    assert [a["estimate"] for a in task["actions"]] == list(ref.estimates)
    assert [a["trials"] for a in task["actions"]] == list(ref.trials)
    # J = 1 - R + rho C: 1.2 for rough, 0.05 + 1 = 1.05 for fine -> fine is optimal
    assert [a["J"] for a in task["actions"]] == pytest.approx([1.2, 1.05])
    assert task["best"] == "grasp_fine"
    assert task["actions"][1]["probability"] > 0.9  # repeated runs converge
    # persisted: what the store holds is the same state
    assert services.store.learned(net_id)["work"] == ref.to_dict()


async def test_an_interrupted_run_resumes_from_the_stored_marking(tmp_path: Path) -> None:
    data = tmp_path / "data"
    first = Services.open(Settings(data=data, local_processes=None))
    app = create_app(services=first)
    async with httpx.AsyncClient(
        transport=httpx.ASGITransport(app=app), base_url="http://127.0.0.1"
    ) as c:
        run_id = await post_run(c, example_doc("exec/stepped.json"))
        await c.post(f"/api/runs/{run_id}/start")
        await c.post(f"/api/runs/{run_id}/step")
        before = (await c.get(f"/api/runs/{run_id}")).json()
        records_before = (await c.get(f"/api/runs/{run_id}/records")).json()
    assert before["state"] == "running" and before["marking"] == {"m1": 1}
    # the process "dies": nothing is shut down, the store is simply reopened
    first.store.close()
    second = Services.open(Settings(data=data, local_processes=None))
    try:
        app = create_app(services=second)
        async with httpx.AsyncClient(
            transport=httpx.ASGITransport(app=app), base_url="http://127.0.0.1"
        ) as c:
            view = (await c.get(f"/api/runs/{run_id}")).json()
            assert view["state"] == "interrupted"
            assert view["marking"] == before["marking"]
            assert view["last_seq"] == before["last_seq"]
            assert (await c.get(f"/api/runs/{run_id}/records")).json() == records_before
            view = (await c.post(f"/api/runs/{run_id}/resume")).json()
            assert view["state"] == "running"
            new = (await c.get(f"/api/runs/{run_id}/records?after={before['last_seq']}")).json()
            assert new[0]["type"] == "run_started" and new[0]["marking"] == before["marking"]
            assert new[0]["seq"] == before["last_seq"] + 1
            # the token in m1 is re-dispatched under a new incarnation's request id
            again = [r for r in new if r["type"] == "dispatched"]
            assert again and again[0]["place"] == "m1"
            assert again[0]["request_id"].startswith(f"{run_id}-2:")
            await c.post(f"/api/runs/{run_id}/step")
            await c.post(f"/api/runs/{run_id}/step")
            view = await await_run(c, run_id, {"finished"})
            assert view["marking"] == {"p3": 1}
            records = (await c.get(f"/api/runs/{run_id}/records")).json()
            assert [r["seq"] for r in records] == list(range(1, len(records) + 1))
            assert _replay(example_doc("exec/stepped.json"), records)[records[-1]["seq"]] == {
                "p3": 1
            }
    finally:
        second.close()


async def test_an_unreachable_task_server_is_a_503_naming_it(tmp_path: Path) -> None:
    port = free_port()  # nobody listens there
    loc = tmp_path / "locations.toml"
    loc.write_text(
        f'[servers.arm]\nurl = "ws://127.0.0.1:{port}"\ntoken = "t"\n'
        '[actions]\nlocate_blob = "arm"\ngrasp_object = "arm"\ngo_home = "arm"\n',
        encoding="utf-8",
    )
    services = Services.open(Settings(data=tmp_path / "data", locations=loc, local_processes=None))
    try:
        app = create_app(services=services)
        async with httpx.AsyncClient(
            transport=httpx.ASGITransport(app=app), base_url="http://127.0.0.1"
        ) as c:
            net = (await c.post("/api/nets", json=example_doc("exec/pick_place.json"))).json()["id"]
            r = await c.post("/api/runs", json={"net_id": net})
            assert r.status_code == 201, r.text
            run_id = r.json()["id"]
            r = await c.post(f"/api/runs/{run_id}/start")
            assert r.status_code == 503
            assert r.json()["error"]["element"] == "task server arm"
            assert f"127.0.0.1:{port}" in r.json()["error"]["message"]
            assert (await c.get(f"/api/runs/{run_id}")).json()["state"] == "created"
            assert (await c.get(f"/api/runs/{run_id}/records")).json() == []
            # stopping a run that never started needs no executor
            assert (await c.post(f"/api/runs/{run_id}/stop")).json()["state"] == "stopped"
    finally:
        services.close()


GATED_CHAIN = net_doc(
    "go>t0>m1>t1>m2>t2>done",
    name="gated chain without a step place",
    roles={"go": "control"},
    tasks=[task("m1", ("move_a",)), task("m2", ("move_b",))],
    interpretation={"goal_marking": {"done": 1}},
)


async def test_step_on_a_net_without_step_place_grants_one_firing_each(
    client: httpx.AsyncClient,
) -> None:
    run_id = await post_run(client, GATED_CHAIN, time_scale=0.0, finish_on_dead=False)
    view = (await client.post(f"/api/runs/{run_id}/start")).json()
    assert view["state"] == "running" and not view["stepping"] and view["step_pending"] == 0
    view = (await client.post(f"/api/runs/{run_id}/step", json={"reason": "one by one"})).json()
    assert (view["state"], view["stepping"], view["step_pending"]) == ("paused", True, 1)
    view = (await client.post(f"/api/runs/{run_id}/step")).json()
    assert (view["state"], view["step_pending"]) == ("paused", 2)
    # Nothing is fireable until the operator's token: then both grants are spent,
    # t0 and t1, and their actions (instant, simulated) are dispatched and run.
    r = await client.post(
        f"/api/runs/{run_id}/tokens", json={"place": "go", "delta": 1, "reason": "object placed"}
    )
    assert r.status_code == 200
    records = await await_records(
        client,
        run_id,
        lambda rs: [r["place"] for r in rs if r["type"] == "action_finished"] == ["m1", "m2"],
    )
    view = (await client.get(f"/api/runs/{run_id}")).json()
    assert view["marking"] == {"m2": 1}  # t2 waits for the next step
    assert (view["state"], view["stepping"], view["step_pending"]) == ("paused", True, 0)
    fired = [(r["transition"], r["step_pending"]) for r in records if r["type"] == "fired"]
    assert fired == [("t0", 1), ("t1", 0)]
    assert [r["place"] for r in records if r["type"] == "dispatched"] == ["m1", "m2"]
    grants = [(r["who"], r["why"], r["pending"]) for r in records if r["type"] == "step_granted"]
    assert grants == [("api", "one by one", 1), ("api", "step", 2)]
    assert [r["why"] for r in records if r["type"] == "paused"] == ["step mode"]
    changes = [(r["place"], r["why"]) for r in records if r["type"] == "token_changed"]
    assert changes == [("go", "object placed")]
    # the service's replay (records validated, step_granted included) = a second replay
    last = records[-1]["seq"]
    replayed = (await client.get(f"/api/runs/{run_id}/marking", params={"seq": last})).json()
    assert replayed["marking"] == _replay(GATED_CHAIN, records)[last] == {"m2": 1}

    view = (await client.post(f"/api/runs/{run_id}/step")).json()
    assert view["state"] == "finished" and view["marking"] == {"done": 1}
    assert not view["stepping"]
    r = await client.post(f"/api/runs/{run_id}/step")
    assert r.status_code == 409
    err = r.json()["error"]
    assert err["element"] == f"run {run_id}" and "finished" in err["message"]


async def test_resume_leaves_step_mode_and_drops_unspent_grants(
    client: httpx.AsyncClient,
) -> None:
    run_id = await post_run(client, GATED_CHAIN, time_scale=0.0, finish_on_dead=False)
    await client.post(f"/api/runs/{run_id}/start")
    for _ in range(3):
        await client.post(f"/api/runs/{run_id}/step")
    view = (await client.post(f"/api/runs/{run_id}/resume", json={"reason": "free run"})).json()
    assert view["state"] == "running" and not view["stepping"] and view["step_pending"] == 0
    await client.post(
        f"/api/runs/{run_id}/tokens", json={"place": "go", "delta": 1, "reason": "object placed"}
    )
    view = await await_run(client, run_id, {"finished"})
    assert view["marking"] == {"done": 1}
    records = (await client.get(f"/api/runs/{run_id}/records")).json()
    (resumed,) = [r for r in records if r["type"] == "resumed"]
    assert (resumed["why"], resumed["cleared_steps"]) == ("free run", 3)
    # free running: the firings carry no step field at all (stored as before)
    assert [("step_pending" in r) for r in records if r["type"] == "fired"] == [False] * 3


async def test_a_run_created_in_step_mode_holds_from_its_first_firing(
    client: httpx.AsyncClient,
) -> None:
    doc = {**GATED_CHAIN, "net": {**GATED_CHAIN["net"]}}
    doc["net"]["places"] = [
        {**p, "initial_tokens": 1} if p["id"] == "go" else p for p in GATED_CHAIN["net"]["places"]
    ]
    run_id = await post_run(client, doc, time_scale=0.0, step_mode=True)
    view = (await client.post(f"/api/runs/{run_id}/start")).json()
    # t0 is fireable at m0, yet held: the run starts in step mode, no grant yet.
    assert (view["state"], view["stepping"], view["step_pending"]) == ("paused", True, 0)
    assert view["marking"] == {"go": 1} and view["options"]["step_mode"] is True
    records = (await client.get(f"/api/runs/{run_id}/records")).json()
    assert [r["type"] for r in records] == ["run_started", "paused"]
    await client.post(f"/api/runs/{run_id}/step")
    records = await await_records(
        client, run_id, lambda rs: any(r["type"] == "action_finished" for r in rs)
    )
    assert [r["transition"] for r in records if r["type"] == "fired"] == ["t0"]
    view = (await client.post(f"/api/runs/{run_id}/resume")).json()
    await await_run(client, run_id, {"finished"})
    view = (await client.get(f"/api/runs/{run_id}")).json()
    assert view["marking"] == {"done": 1}


THREE_SURE = {
    "name": "three sure locates",
    "net": CHOICE["net"],
    "interpretation": {
        "primitive_tasks": [
            {
                "place": "work",
                "actions": [
                    {"name": "avg1", "reliability": 1.0, "cost": 1.0},
                    {"name": "avg4", "reliability": 1.0, "cost": 4.0},
                    {"name": "avg16", "reliability": 1.0, "cost": 16.0},
                ],
                "success_transitions": ["t_ok"],
                "failure_transitions": ["t_fail"],
            }
        ]
    },
}


async def test_runs_without_a_seed_get_fresh_ones_so_a_series_explores(
    client: httpx.AsyncClient,
) -> None:
    """Runs created without a seed (as the monitor does) each get a fresh
    seed, stored with the run. With one seed for all, every run drew the
    same u: here u = Random(0).random() = 0.844 fell into avg16's exploration
    share for runs 1-4 and avg4's after, so avg1 -- eq. (10)'s target from
    the first step, p = 1 -- was never tried (the Puma demo's 'p = 1 with 0
    trials'). With fresh seeds avg1 is drawn from p with probability
    1 - 2 eps_n / 3 per run; 12 runs all missing it has probability < 1e-6."""
    net_id = (await client.post("/api/nets", json=THREE_SURE)).json()["id"]
    seeds = []
    for _ in range(12):
        r = await client.post("/api/runs", json={"net_id": net_id, "backend": "simulated"})
        view = r.json()
        seeds.append(view["options"]["seed"])
        await client.post(f"/api/runs/{view['id']}/start")
        await await_run(client, view["id"], {"finished"})
        records = (await client.get(f"/api/runs/{view['id']}/records")).json()
        assert records[0]["seed"] == view["options"]["seed"]  # run_started: reproducible
    assert len(set(seeds)) == 12
    task = (await client.get(f"/api/nets/{net_id}/learning")).json()["tasks"]["work"]
    trials = {a["name"]: a["trials"] for a in task["actions"]}
    assert trials["avg1"] >= 1
    # an explicit seed is kept as given
    r = await client.post("/api/runs", json={"net_id": net_id, "backend": "simulated", "seed": 7})
    assert r.json()["options"]["seed"] == 7


async def test_simulated_errors_report_their_exit_events_so_the_puma_net_recovers(
    client: httpx.AsyncClient,
) -> None:
    """On the simulated backend an unsuccessful action reports the events of
    its exit's condition (the Puma net's t_not_found needs object_not_found);
    without them a failed locate left the run dead instead of recovering."""
    doc = example_doc("puma_pick_and_place.json")
    net_id = (await client.post("/api/nets", json=doc)).json()["id"]
    errors = 0
    for seed in range(6):
        r = await client.post(
            "/api/runs",
            json={
                "net_id": net_id,
                "backend": "simulated",
                "time_scale": 0,
                "seed": seed,
                "policy": "first",
            },
        )
        run_id = r.json()["id"]
        await client.post(f"/api/runs/{run_id}/start")
        view = await await_run(client, run_id, {"finished"})
        records = (await client.get(f"/api/runs/{run_id}/records?limit=10000")).json()
        errors += sum(
            1 for x in records if x["type"] == "action_finished" and x["status"] == "error"
        )
        assert records[-1]["reason"] == "goal", records[-1]
        assert view["marking"] == {"done": 1} or view["marking"].get("done") == 1
    assert errors >= 1  # locate_avg1 (R = 0.55) failed in some run and was recovered from

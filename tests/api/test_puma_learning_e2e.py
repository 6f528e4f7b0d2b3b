"""The Puma learning demo: repeated runs of the Puma pick-and-place on the real
simulated robot converge to the best locate-object action.

``rtm serve`` with the default local file (the Puma driver and the Puma task
server, the robot as fast as it goes), a fresh data directory; the net runs
RUNS times in sequence through the REST API. Then the service's learner of
the primitive task ``locate`` is checked against the records of those runs:
its steps and trials are the locate ``action_finished`` records, its
estimates their sample means (eq. 8), its probabilities the closed form of
eq. 9 -- p(n) = mean of lambda(1..n) -- with lambda of eq. 10 recomputed
here from the recorded outcome sequence, and locate_avg4 (J = 0.29, against
0.51 for avg1 and 1.0 for avg16) holds the largest probability.

Why RUNS = 30 and p(avg4) > 1/2: eq. 9's closed form makes p(avg4) the
fraction of the n steps in which avg4 minimised J_hat; above 1/2 it was the
eq. 10 winner in most steps. A Monte Carlo of this very system (the driver's
Camera and LocateAlgorithm, the service's ActionLearner with exploration 1,
run seeds 0..29; it reproduces the real runs' locate sequence action for
action on the driver seeds tried) gives, over 1000 driver seeds, p(avg4) >
1/2 and avg4 the best in 93 % of them (the misses: an early avg4 failure
while avg1 is lucky, which 30 runs do not yet undo); for driver seed 0, the
one ``rtm serve`` starts, p(avg4) = 0.914 after 35 steps. docs/learning.md,
"On the Puma demo", has the figures.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import httpx
import pytest

from backend.learning import ActionLearner
from tests.conftest import await_run, free_port, post_run, puma_serve, run_example

NET_ID = "puma_pick_and_place"
RUNS = 30
EXTRA_RUNS = 3  # made by examples/puma_learning.py after the test's own runs
PICTURES = {"locate_avg1": 1, "locate_avg4": 4, "locate_avg16": 16}


def _finished(c: httpx.Client, run_id: str, timeout: float = 240.0) -> dict[str, Any]:
    """The run's row once it stopped running (from the run list, which reads
    the store only; see the report on GET /api/runs/{id} while a run flushes)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        rows = {r["id"]: r for r in c.get("/api/runs", params={"net_id": NET_ID}).json()}
        if rows[run_id]["state"] != "running":
            return rows[run_id]
        time.sleep(0.2)
    pytest.fail(f"run {run_id} still running after {timeout} s")


def _locate_outcomes(c: httpx.Client, run_id: str) -> list[tuple[str, str]]:
    records = c.get(f"/api/runs/{run_id}/records").json()
    out = []
    for r in records:
        if r["type"] == "action_finished" and r["place"] == "locate" and not r["ignored"]:
            # The camera's cost is the number of pictures averaged.
            assert r["cost"] == PICTURES[r["action"]], r
            assert r["status"] in ("success", "error"), r  # the net has no locate failure
            out.append((r["action"], r["status"]))
    return out


def closed_form(
    outcomes: list[tuple[str, str]], costs: dict[str, float], rho: float
) -> tuple[dict[str, float], dict[str, float]]:
    """Sample means (eq. 8, 1.0 before any trial) and p(n) = mean of
    lambda(1..n) (eq. 9), lambda (eq. 10) being the indicator of the least
    J_hat = 1 - R_hat + rho C after each step, split equally among ties.

    Written apart from backend.learning: sums and counts, no running means."""
    names = list(costs)
    wins = {a: 0 for a in names}
    succ = {a: 0 for a in names}
    tried = {a: 0 for a in names}
    lam_sum = {a: 0.0 for a in names}
    for action, status in outcomes:
        tried[action] += 1
        wins[action] += status == "success"
        succ = {a: (wins[a] / tried[a] if tried[a] else 1.0) for a in names}
        j = {a: 1.0 - succ[a] + rho * costs[a] for a in names}
        best = [a for a in names if j[a] == min(j.values())]
        for a in best:
            lam_sum[a] += 1.0 / len(best)
    n = len(outcomes)
    return succ, {a: lam_sum[a] / n for a in names}


def _check_learner(task: dict[str, Any], outcomes: list[tuple[str, str]], rho: float) -> None:
    acts = {a["name"]: a for a in task["actions"]}
    assert list(acts) == list(PICTURES)
    # (a) one step per locate action_finished record, trials and errors per action
    assert task["steps"] == len(outcomes)
    for name, a in acts.items():
        assert a["trials"] == sum(1 for x, _ in outcomes if x == name), name
        assert a["errors"] == sum(1 for x, s in outcomes if x == name and s == "error"), name
    # (b) eq. 8 and (c) eq. 9, from the recorded outcome sequence
    means, probs = closed_form(outcomes, {n: a["cost"] for n, a in acts.items()}, rho)
    for name, a in acts.items():
        assert a["estimate"] == pytest.approx(means[name], abs=1e-12), name
        assert a["probability"] == pytest.approx(probs[name], abs=1e-12), name
    assert sum(a["probability"] for a in acts.values()) == pytest.approx(1.0, abs=1e-12)


def test_closed_form_by_hand() -> None:
    """The test's recomputation on a sequence worked out by hand: rho 1/16.
    Step 1 avg1 fails: R_hat (0, 1, 1), J (1.06, 0.25, 1) -> lambda avg4.
    Step 2 avg4 succeeds: same winner. Step 3 avg1 succeeds: R_hat avg1 1/2,
    J avg1 0.5625 > 0.25 -> avg4. p = (0, 1, 0) after 3 steps."""
    costs = {"locate_avg1": 1.0, "locate_avg4": 4.0, "locate_avg16": 16.0}
    seq = [("locate_avg1", "error"), ("locate_avg4", "success"), ("locate_avg1", "success")]
    means, probs = closed_form(seq, costs, 1 / 16)
    assert means == {"locate_avg1": 0.5, "locate_avg4": 1.0, "locate_avg16": 1.0}
    assert probs == {"locate_avg1": 0.0, "locate_avg4": 1.0, "locate_avg16": 0.0}
    # Before any failure avg1 (J_hat = 1/16) wins; a tie splits the mass.
    _, p1 = closed_form([("locate_avg16", "success")], costs, 1 / 16)
    assert p1 == {"locate_avg1": 1.0, "locate_avg4": 0.0, "locate_avg16": 0.0}
    _, tie = closed_form([("a", "success")], {"a": 1.0, "b": 1.0}, 0.5)
    assert tie == {"a": 0.5, "b": 0.5}


@pytest.mark.slow
def test_repeated_puma_runs_converge_to_locate_avg4(tmp_path: Path) -> None:
    with (
        puma_serve(tmp_path / "data", "--robot-realtime-factor", "0") as srv,  # unpaced robot
        httpx.Client(base_url=srv.url, timeout=60) as c,
    ):
        before = c.get(f"/api/nets/{NET_ID}/learning").json()
        assert before["tasks"]["locate"]["steps"] == 0  # fresh data directory
        outcomes: list[tuple[str, str]] = []
        for seed in range(RUNS):
            r = c.post("/api/runs", json={"net_id": NET_ID, "seed": seed})
            assert r.status_code == 201, r.text
            run_id = r.json()["id"]
            assert c.post(f"/api/runs/{run_id}/start").status_code == 200
            row = _finished(c, run_id)
            assert row["state"] == "finished", row
            got = _locate_outcomes(c, run_id)
            # Recovery retries the locate only after an error: every
            # locate of a run but its last one failed.
            assert got, run_id
            assert all(s == "error" for _, s in got[:-1]), got
            outcomes += got
        learning = c.get(f"/api/nets/{NET_ID}/learning").json()
        assert learning["rho"] == pytest.approx(1 / 16)  # 1 / max C (III.A)
        task = learning["tasks"]["locate"]
        _check_learner(task, outcomes, learning["rho"])
        # (d) convergence to the action of least J
        probs = {a["name"]: a["probability"] for a in task["actions"]}
        assert task["best"] == "locate_avg4" == max(probs, key=probs.__getitem__), probs
        assert probs["locate_avg4"] > 0.5, (probs, outcomes)

        # The user-facing script continues the same learner.
        extra = ("--runs", str(EXTRA_RUNS), "--first-seed", str(RUNS))
        out = run_example("puma_learning.py", "--json", *extra, url=srv.url, timeout=600)
        assert out.returncode == 0, out.stderr
        result = json.loads(out.stdout)
        assert [r["seed"] for r in result["runs"]] == list(range(RUNS, RUNS + EXTRA_RUNS))
        for entry in result["runs"]:
            assert entry["locates"] == [list(x) for x in _locate_outcomes(c, entry["run_id"])], (
                entry
            )
            outcomes += [tuple(x) for x in entry["locates"]]
            # What it printed after each run: eq. 9 on the outcomes so far.
            _, probs = closed_form(outcomes, {n: float(k) for n, k in PICTURES.items()}, 1 / 16)
            assert entry["probabilities"] == pytest.approx(probs, abs=1e-12)
        final = c.get(f"/api/nets/{NET_ID}/learning").json()["tasks"]["locate"]
        assert result["task"] == final
        _check_learner(final, outcomes, learning["rho"])

        # --reset: a fresh experiment; the learner then knows one run only.
        out = run_example(
            "puma_learning.py",
            "--json",
            "--reset",
            "--runs",
            "1",
            "--first-seed",
            "0",
            url=srv.url,
            timeout=600,
        )
        assert out.returncode == 0, out.stderr
        (entry,) = json.loads(out.stdout)["runs"]
        fresh = c.get(f"/api/nets/{NET_ID}/learning").json()["tasks"]["locate"]
        _check_learner(fresh, [tuple(x) for x in entry["locates"]], learning["rho"])


def test_example_script_refuses_bad_input_with_exit_2() -> None:
    url = f"http://127.0.0.1:{free_port()}"  # nothing listens there
    out = run_example("puma_learning.py", "--runs", "0", url=url)
    assert out.returncode == 2 and "--runs must be at least 1" in out.stderr, out
    out = run_example("puma_learning.py", "--first-seed", "-1", url=url)
    assert out.returncode == 2 and "--first-seed must be >= 0" in out.stderr, out
    out = run_example("puma_learning.py", "--runs", "1", url=url)
    assert out.returncode == 2 and f"no service at {url}" in out.stderr, out
    assert "Traceback" not in out.stderr


# -- DELETE /api/nets/{id}/learning: a fresh experiment without a fresh data dir --


async def _locates_async(c: httpx.AsyncClient, run_id: str) -> list[tuple[str, str]]:
    recs = (await c.get(f"/api/runs/{run_id}/records")).json()
    return [
        (r["action"], r["status"])
        for r in recs
        if r["type"] == "action_finished" and r["place"] == "locate" and not r["ignored"]
    ]


@pytest.mark.anyio
async def test_reset_learning_starts_every_learner_afresh(
    client: httpx.AsyncClient, services: Any
) -> None:
    for seed in range(4):
        run_id = await post_run(client, NET_ID, start=True, seed=seed, time_scale=0.0)
        await await_run(client, run_id, {"finished"}, 30)
    before = (await client.get(f"/api/nets/{NET_ID}/learning")).json()
    assert before["tasks"]["locate"]["steps"] >= 4
    r = await client.delete(f"/api/nets/{NET_ID}/learning")
    assert r.status_code == 200, r.text
    view = r.json()
    assert view == (await client.get(f"/api/nets/{NET_ID}/learning")).json()
    assert view["rho"] == before["rho"]
    for task, t in view["tasks"].items():
        k = len(t["actions"])
        assert t["steps"] == 0, task
        for a in t["actions"]:
            assert (a["trials"], a["errors"], a["estimate"]) == (0, 0, 1.0), (task, a)
            assert a["probability"] == pytest.approx(1.0 / k, abs=1e-15)
    # the store holds the fresh states too (a restarted service starts afresh)
    costs = [a["cost"] for a in view["tasks"]["locate"]["actions"]]
    fresh = ActionLearner("locate", list(PICTURES), costs, view["rho"], exploration=1.0)
    assert services.store.learned(NET_ID)["locate"] == fresh.to_dict()
    # the next run learns from scratch: steps are its own locate records only
    run_id = await post_run(client, NET_ID, start=True, seed=99, time_scale=0.0)
    await await_run(client, run_id, {"finished"}, 30)
    after = (await client.get(f"/api/nets/{NET_ID}/learning")).json()["tasks"]["locate"]
    mine = await _locates_async(client, run_id)
    assert after["steps"] == len(mine) >= 1
    means, probs = closed_form(mine, {a["name"]: a["cost"] for a in after["actions"]}, 1 / 16)
    assert {a["name"]: a["probability"] for a in after["actions"]} == pytest.approx(probs)
    assert {a["name"]: a["estimate"] for a in after["actions"]} == pytest.approx(means)


@pytest.mark.anyio
async def test_reset_learning_refuses_unknown_nets_and_live_runs(
    client: httpx.AsyncClient,
) -> None:
    r = await client.delete("/api/nets/no_such_net/learning")
    assert r.status_code == 404
    assert r.json()["error"]["element"] == "net no_such_net"
    # seconds per action: still live
    run_id = await post_run(client, NET_ID, start=True, seed=0, time_scale=1.0)
    assert (await client.post(f"/api/runs/{run_id}/pause")).status_code == 200
    r = await client.delete(f"/api/nets/{NET_ID}/learning")
    assert r.status_code == 409, r.text
    err = r.json()["error"]
    assert err["element"] == f"net {NET_ID}" and run_id in err["message"]
    assert (await client.post(f"/api/runs/{run_id}/stop")).status_code == 200
    await await_run(client, run_id, {"stopped", "finished"}, 30)
    assert (await client.delete(f"/api/nets/{NET_ID}/learning")).status_code == 200

"""The analyses added to the service (evaluate, learn, gspn, reliability),
through the API, against closed forms: a sequence of two primitive tasks
(R = R1 R2, C = (C1 + C2) / 2, J = 1 - R + rho C, eqs. 5-7), a two-state cycle
(steady state mu / (lambda + mu)), a race of two exponentials
(P(success) = a / (a + b), E[T] = 1 / (a + b))."""

from __future__ import annotations

from typing import Any

import httpx
import pytest

from tests.conftest import net_doc, post_net, task

# each analysis runs in a spawned job process (seconds each on a loaded machine)
pytestmark = [pytest.mark.anyio, pytest.mark.slow]

SEQ = net_doc(
    "a>t1>b>t2",
    name="two tasks",
    marking={"a": 1},
    tasks=[
        task("a", ("a1", 0.9, 2.0)),
        task("b", ("b_fast", 0.6, 1.0), ("b_sure", 0.99, 4.0)),
    ],
)


def _cycle(lam: float, mu: float) -> dict[str, Any]:
    return net_doc(
        "up>fail>down>repair>up",
        name="two-state cycle",
        marking={"up": 1},
        timing={"transitions": {"fail": {"rate_per_s": lam}, "repair": {"rate_per_s": mu}}},
    )


def _race(a: float, b: float) -> dict[str, Any]:
    return net_doc(
        "go>t_ok>ok go>t_ko>ko",
        name="race",
        marking={"go": 1},
        places="go ok ko",
        interpretation={"goal_marking": {"ok": 1}},
        timing={"transitions": {"t_ok": {"rate_per_s": a}, "t_ko": {"rate_per_s": b}}},
    )


async def test_evaluate_matches_eqs_5_to_7(client: httpx.AsyncClient) -> None:
    net = await post_net(client, SEQ)
    r = await client.post(f"/api/nets/{net}/analysis/evaluate", json={})
    assert r.status_code == 200, r.text
    out = r.json()
    rho = 1 / 4.0  # 1 / max C
    assert out["rho"] == rho
    j = {n: 1 - rel + rho * c for n, rel, c in (("b_fast", 0.6, 1.0), ("b_sure", 0.99, 4.0))}
    best_b = min(j, key=j.__getitem__)
    r_b, c_b = (0.6, 1.0) if best_b == "b_fast" else (0.99, 4.0)
    assert out["tasks"]["b"]["action"] == best_b
    best = out["best"]
    assert best["R"] == pytest.approx(0.9 * r_b)
    assert best["string"] == "a b"
    assert best["C"] == pytest.approx((2.0 + c_b) / 2)  # eq. (7): the mean
    assert best["J"] == pytest.approx(1 - 0.9 * r_b + rho * (2.0 + c_b) / 2)


async def test_learn_simulation_finds_the_optimal_action(client: httpx.AsyncClient) -> None:
    net = await post_net(client, SEQ)
    r = await client.post(f"/api/nets/{net}/analysis/learn", json={"episodes": 400, "seed": 7})
    assert r.status_code == 200, r.text
    b = r.json()["tasks"]["b"]
    rho = 0.25
    assert (
        b["optimal"]
        == min(
            (("b_fast", 1 - 0.6 + rho * 1.0), ("b_sure", 1 - 0.99 + rho * 4.0)), key=lambda x: x[1]
        )[0]
    )
    final = b["final"]
    assert sum(a["trials"] for a in final["actions"]) == final["steps"] == 400
    assert sum(a["probability"] for a in final["actions"]) == pytest.approx(1.0)
    assert b["final_choice"] == b["optimal"]
    r = await client.post(f"/api/nets/{net}/analysis/learn", json={"episodes": -1})
    assert r.status_code == 422 and r.json()["error"]["element"] == "params.episodes"


async def test_gspn_steady_state_of_a_two_state_cycle(client: httpx.AsyncClient) -> None:
    lam, mu = 0.5, 2.0
    net = await post_net(client, _cycle(lam, mu))
    r = await client.post(f"/api/nets/{net}/analysis/gspn", json={})
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["mean_tokens"]["up"] == pytest.approx(mu / (lam + mu), rel=1e-8)
    assert out["throughput"]["fail"] == pytest.approx(lam * mu / (lam + mu), rel=1e-8)


async def test_reliability_of_a_race(client: httpx.AsyncClient) -> None:
    a, b = 3.0, 1.0
    net = await post_net(client, _race(a, b))
    r = await client.post(f"/api/nets/{net}/analysis/reliability", json={"deadlines": [0.5]})
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["p_success"] == pytest.approx(a / (a + b), rel=1e-8)
    assert out["mean_time"] == pytest.approx(1 / (a + b), rel=1e-6)
    import math

    assert out["cdf"][0]["p"] == pytest.approx(1 - math.exp(-(a + b) * 0.5), rel=1e-6)
    # a net without rates: 422 naming the element, not a 500
    r = await client.post("/api/nets/mutex/analysis/gspn", json={})
    assert r.status_code == 422 and r.json()["error"]["element"]

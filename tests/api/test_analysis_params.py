"""Bad analysis parameters are a 422 naming the parameter, never a 500 with
Python's ``int()`` message (the integer limits of qualitative and
coverability used to go through a bare ``int(...)``)."""

from __future__ import annotations

import httpx
import pytest

# each analysis runs in a spawned job process
pytestmark = [pytest.mark.anyio, pytest.mark.slow]

BAD = [
    ("qualitative", "max_states", "abc"),
    ("qualitative", "max_states", None),
    ("qualitative", "max_states", [1]),
    ("qualitative", "max_states", 1.5),  # used to be truncated to 1 silently
    ("qualitative", "max_states", 0),
    ("coverability", "max_nodes", "x"),
    ("coverability", "max_nodes", 2.5),
    ("learn", "episodes", 0),  # nothing learned yet would be shown as "learned"
]


@pytest.mark.parametrize(("kind", "key", "value"), BAD)
async def test_bad_integer_limit_is_422_naming_it(
    client: httpx.AsyncClient, kind: str, key: str, value: object
) -> None:
    r = await client.post(f"/api/nets/mutex/analysis/{kind}", json={key: value})
    assert r.status_code == 422, r.text
    err = r.json()["error"]
    assert err["element"] == f"params.{key}"
    assert "integer" in err["message"]


async def test_good_limits_still_work(client: httpx.AsyncClient) -> None:
    # mutex: each process idle, waiting or critical (3 x 3 = 9), less the
    # one marking with both critical (the semaphore forbids it): 8
    r = await client.post("/api/nets/mutex/analysis/qualitative", json={"max_states": 100})
    assert r.status_code == 200, r.text
    assert r.json()["reachable_markings"] == 8
    r = await client.get("/api/nets/mutex/analysis/coverability?max_nodes=100")
    assert r.status_code == 200, r.text
    assert r.json()["complete"] is True


@pytest.mark.parametrize(
    ("kind", "key"), [("gspn", "max_state"), ("qualitative", "tol"), ("reliability", "deadline")]
)
async def test_unknown_parameter_is_422_naming_it(
    client: httpx.AsyncClient, kind: str, key: str
) -> None:
    # a typo used to be ignored silently: the analysis ran with its default
    r = await client.post(f"/api/nets/mutex/analysis/{kind}", json={key: 1})
    assert r.status_code == 422, r.text
    err = r.json()["error"]
    assert err["element"] == f"params.{key}"
    assert "unknown parameter" in err["message"]


def test_every_analysis_declares_its_parameters() -> None:
    from backend.analysis.catalogue import PARAMS, RESULTS
    from backend.services.analyses import ANALYSES

    assert set(PARAMS) == set(ANALYSES) == set(RESULTS)


@pytest.mark.parametrize(
    ("kind", "params", "element"),
    [
        # used to be 500s with Python's TypeError / ValueError
        ("evaluate", {"policy": "learned", "probabilities": {"p1": [1]}}, "params.probabilities"),
        (
            "evaluate",
            {"policy": "learned", "probabilities": {"p1": {"prepare": "x"}}},
            "params.probabilities",
        ),
        # used to be read as 1 (a bool is an int in Python)
        ("reliability", {"reliability": {"locate": True}}, "params.reliability"),
        ("reliability", {"success": {"done": True}}, "params.success"),
    ],
)
async def test_bad_mapping_parameters_are_422(
    client: httpx.AsyncClient, kind: str, params: dict, element: str
) -> None:
    net = "fig1a" if kind == "evaluate" else "puma_pick_and_place"
    r = await client.post(f"/api/nets/{net}/analysis/{kind}", json=params)
    assert r.status_code == 422, r.text
    assert r.json()["error"]["element"] == element

"""``rtm run`` on the real simulated Puma (driver unpaced, its trace on):
the learned policy with ``--state`` over repeated runs, and the run's MCAP
recording and XES log read back by the ``mcap`` and pm4py readers.

The stack is the demo's minus the browser (tests/conftest.py's ``puma_stack``):
``python -m robot_sim.driver --realtime-factor 0 --trace FILE`` and
``rtm task-server --config nets/examples/puma/tasks.toml``.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.conftest import puma_stack, rtm_run_puma
from tests.export.helpers import read_xes_pm4py

RUNS = 20

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Path, Path]]:
    tmp = tmp_path_factory.mktemp("puma-outputs")
    trace = tmp / "trace.jsonl"
    # driver seed 0, the one rtm serve starts (docs/learning.md has its learning curve)
    with puma_stack(tmp, "--seed", "0", "--trace", str(trace)) as (_, loc):
        yield loc, trace


def locate_p(state: Path) -> dict[str, float]:
    task = json.loads(state.read_text(encoding="utf-8"))["tasks"]["locate"]
    return {a["name"]: a["probability"] for a in task["actions"]}


def test_learned_runs_with_state_raise_p_of_locate_avg4(
    stack: tuple[Path, Path], tmp_path: Path
) -> None:
    loc, _ = stack
    state = tmp_path / "learning.json"
    finished: Counter[str] = Counter()
    history = []
    for seed in range(RUNS):
        code, recs, err = rtm_run_puma(loc, "--state", str(state), "--seed", str(seed))
        assert code == 0, err
        action = {r["request_id"]: r["action"] for r in recs if r["type"] == "dispatched"}
        # each dispatch says how its action was chosen, as in service runs
        draws = {r["selection"]["draw"] for r in recs if r["type"] == "dispatched"}
        assert draws <= {"exploration", "probability"}, draws
        finished.update(
            action[r["request_id"]]
            for r in recs
            if r["type"] == "action_finished" and r["place"] == "locate" and not r.get("ignored")
        )
        history.append(locate_p(state))
    # Uniform before the first update (eq. 9 starts at 1/r), avg4 on top after.
    assert history[-1]["locate_avg4"] > 1 / 3 + 0.1
    assert max(history[-1], key=history[-1].get) == "locate_avg4"
    assert history[-1]["locate_avg4"] > history[0]["locate_avg4"]
    # The saved learner counted exactly the locate outcomes of the runs' records.
    task = json.loads(state.read_text(encoding="utf-8"))["tasks"]["locate"]
    assert {a["name"]: a["trials"] for a in task["actions"]} == {
        name: finished[name] for name in ("locate_avg1", "locate_avg4", "locate_avg16")
    }
    assert task["steps"] == sum(finished.values())


def test_mcap_and_xes_of_a_puma_run_hold_every_channel(
    stack: tuple[Path, Path], tmp_path: Path
) -> None:
    from mcap.reader import make_reader

    loc, trace = stack
    mcap_path, xes_path = tmp_path / "run.mcap", tmp_path / "run.xes"
    code, recs, err = rtm_run_puma(
        loc,
        *("--policy", "highest_reliability", "--seed", "5"),
        *("--mcap", str(mcap_path), "--robot-trace", str(trace), "--xes", str(xes_path)),
    )
    assert code == 0, err
    origin = recs[0]["t_unix_origin"]
    end = origin + recs[-1]["t"]
    samples = [
        json.loads(line)
        for line in trace.read_text(encoding="utf-8").splitlines()
        if origin <= json.loads(line)["unix_s"] <= end
    ]
    assert len(samples) > 100  # the arm moved through the run
    with mcap_path.open("rb") as f:
        reader = make_reader(f)
        counts = Counter(channel.topic for _, channel, _ in reader.iter_messages())
        f.seek(0)
        stats = make_reader(f).get_summary().statistics
    by_place = Counter(
        r["place"]
        for r in recs
        if r["type"] in ("action_started", "action_cancelled")
        or (r["type"] == "action_finished" and not r.get("ignored"))
    )
    want = {
        "/rtm/records": len(recs),
        "/rtm/marking": sum(r["type"] in ("run_started", "fired", "token_changed") for r in recs),
        "/puma/joint_states": len(samples),
        "/tf": 2 * len(samples),  # the tool centre point and the box
        **{f"/rtm/task/{place}": n for place, n in by_place.items()},
    }
    assert dict(counts) == want
    assert stats.message_count == sum(want.values())
    log = read_xes_pm4py(xes_path)
    [trace_events] = list(log)
    assert trace_events.attributes["rtm:policy"] == "highest_reliability"
    assert trace_events.attributes["rtm:seed"] == 5
    kinds = Counter(e["rtm:kind"] for e in trace_events)
    assert kinds["firing"] == sum(r["type"] == "fired" for r in recs)
    assert kinds["action"] == sum(by_place.values())
    assert {e.get("org:resource") for e in trace_events if e["rtm:kind"] == "action"} == {"puma"}

"""The run lifecycle table: every move it lists is made, every other move is
refused -- by ``runs_state.move`` and by the store's conditional update alike
-- and the live run's state follows its typed records."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from backend.executor.records import Fired, Paused, Resumed, RunFinished
from backend.services.runs_state import (
    FINAL,
    MOVES,
    IllegalMove,
    RunState,
    move,
    sources,
    state_after,
)
from backend.store import NotFound, Store

PAIRS = [(a, b) for a in RunState for b in RunState if a is not b]


@pytest.fixture
def store(tmp_path: Path) -> Iterator[Store]:
    s = Store(tmp_path / "runs.sqlite3")
    s.create_net({"name": "n"}, net_id="n")
    try:
        yield s
    finally:
        s.close()


def _run_in(store: Store, state: RunState) -> str:
    """A run put into ``state`` along moves of the table (breadth first)."""
    run_id = store.create_run("n", 1, {}, {}).id
    path = {RunState.CREATED: [RunState.CREATED]}
    frontier = [RunState.CREATED]
    while state not in path:
        nxt = []
        for s in frontier:
            for t in sorted(MOVES[s]):
                if t not in path:
                    path[t] = [*path[s], t]
                    nxt.append(t)
        frontier = nxt
    for step in path[state][1:]:
        move(store, run_id, step)
    assert store.get_run(run_id).state == state
    return run_id


def test_every_state_is_reachable_and_the_final_ones_are_dead_ends() -> None:
    assert set(MOVES) == set(RunState)
    assert set(FINAL) == {RunState.FINISHED, RunState.STOPPED, RunState.FAILED}
    assert all(not MOVES[s] for s in FINAL)


@pytest.mark.parametrize(("frm", "to"), PAIRS, ids=lambda s: s.value)
def test_each_move_is_made_or_refused_as_the_table_says(
    store: Store, frm: RunState, to: RunState
) -> None:
    run_id = _run_in(store, frm)
    if to in MOVES[frm]:
        move(store, run_id, to)
        assert store.get_run(run_id).state == to
    else:
        with pytest.raises(IllegalMove) as err:
            move(store, run_id, to)
        assert err.value.element == f"run {run_id}"
        assert f"{frm.value} -> {to.value}" in str(err.value.problem)
        assert store.get_run(run_id).state == frm  # nothing written


@pytest.mark.parametrize(("frm", "to"), PAIRS, ids=lambda s: s.value)
def test_the_store_writes_a_state_with_records_only_along_the_table(
    store: Store, frm: RunState, to: RunState
) -> None:
    run_id = _run_in(store, frm)
    record = {"seq": 1, "type": "fired", "t": 0.0, "transition": "t"}
    found = store.append_records(run_id, [record], {}, state=to.value, state_from=sources(to))
    assert found == frm
    assert store.get_run(run_id).state == (to if to in MOVES[frm] else frm)
    assert store.records(run_id) == [record]  # the records are kept either way


def test_a_stale_writer_cannot_move_a_run_another_writer_moved(store: Store) -> None:
    run_id = _run_in(store, RunState.RUNNING)
    move(store, run_id, RunState.FINISHED)
    # a writer that still believes the run is running (its check came first)
    assert store.move_run_state(run_id, "interrupted", ("running", "paused")) == "finished"
    assert store.get_run(run_id).state == "finished"
    with pytest.raises(NotFound):
        move(store, "nope", RunState.RUNNING)


def test_the_live_state_follows_typed_records() -> None:
    base = {"seq": 0, "t": 0.0}
    running = RunState.RUNNING
    assert state_after(Paused(**base, who="a", why="w"), running) is RunState.PAUSED
    assert state_after(Resumed(**base, who="a", why="w"), RunState.PAUSED) is running
    done = {"marking": {}, "firings": 3}
    assert state_after(RunFinished(**base, reason="stopped", **done), running) is RunState.STOPPED
    assert state_after(RunFinished(**base, reason="dead", **done), running) is RunState.FINISHED
    assert state_after(Fired(**base, transition="t"), RunState.PAUSED) is RunState.PAUSED

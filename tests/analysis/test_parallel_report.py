"""The qualitative report is the same, key for key and witness for witness,
whether its independent parts run in threads of their own
(:mod:`backend.analysis.parallel`) or one after another (``RTM_THREADS=1``).

The thresholds are lowered to nothing so that small reference nets take
the threaded path; the spy on :class:`Aside` shows it was taken.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from backend.analysis import report
from backend.analysis.parallel import Aside
from backend.petri import CompiledNet
from backend.petri.io import load_net_file
from tests.conftest import ROOT, reference

NETS = [
    reference("mcc", "Philosophers-PT-000005.pnml"),  # deadlocks: a trace, no home marking
    reference("mcc", "Dekker-PT-010.pnml"),
    reference("mcc", "SharedMemory-PT-000005.pnml"),
    reference("pipe", "Courier_Protocol.xml"),
    reference("woped", "Mailbox.pnml"),  # unbounded: the coverability tree (or the limit)
    ROOT / "nets" / "examples" / "puma_pick_and_place.json",  # conditions on its conflicts
]


def _spy_on_asides(monkeypatch: pytest.MonkeyPatch) -> list[Aside]:
    """The list every Aside the report starts is appended to."""
    started: list[Aside] = []

    class Spy(Aside):
        def __init__(self, fn, worth_a_thread: bool) -> None:
            super().__init__(fn, worth_a_thread)
            started.append(self)

    monkeypatch.setattr(report, "Aside", Spy)
    return started


def _report(
    path: Path, monkeypatch: pytest.MonkeyPatch, threads: bool, max_states: int = 20_000
) -> tuple[str, list[Aside]]:
    started = _spy_on_asides(monkeypatch)
    monkeypatch.setenv("RTM_THREADS", "2" if threads else "1")
    doc = load_net_file(path)
    figures = report.qualitative_report(doc, max_states=max_states).figures
    return json.dumps(figures, sort_keys=True), started


@pytest.mark.parametrize("path", NETS, ids=lambda p: p.name)
@pytest.mark.parametrize("dense", [True, False], ids=["dense", "large-net"])
def test_threaded_report_equals_the_serial_one(
    path: Path, dense: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(report, "PARALLEL_EDGES", 0)
    if not dense:
        # As for a net too large for dense vectors: the search starts aside of
        # the invariants, and is called off when they do not show the net
        # structurally bounded and a (compiled) coverability tree is built.
        monkeypatch.setattr(CompiledNet, "small_enough_for_dense", property(lambda self: False))
    serial, serial_parts = _report(path, monkeypatch, threads=False)
    threaded, threaded_parts = _report(path, monkeypatch, threads=True)
    assert threaded == serial
    assert not any(p.threaded for p in serial_parts)
    figures = json.loads(serial)
    if not dense or figures["bounded"] is True:
        assert any(p.threaded for p in threaded_parts)


def test_a_thread_error_reaches_the_caller(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RTM_THREADS", "2")

    def fails() -> int:
        raise MemoryError("no room")

    part = Aside(fails, worth_a_thread=True)
    assert part.threaded
    with pytest.raises(MemoryError, match="no room"):
        part.result()


def test_serial_parts_run_where_they_are_started(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RTM_THREADS", "1")
    order: list[str] = []
    part = Aside(lambda: order.append("part") or 7, worth_a_thread=True)
    order.append("caller")
    assert (part.result(), order, part.threaded) == (7, ["part", "caller"], False)


def test_the_search_aside_is_called_off_when_the_tree_is_to_decide(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """An unbounded net past the dense limit: the search started beside the
    invariants stops at its next buffer growth once they do not show the net
    structurally bounded (the compiled coverability tree then shows it
    unbounded), long before the state limit it would otherwise run to."""
    monkeypatch.setattr(CompiledNet, "small_enough_for_dense", property(lambda self: False))
    path = reference("woped", "MailboxUnbounded.pnml")
    started = _spy_on_asides(monkeypatch)
    monkeypatch.setenv("RTM_THREADS", "2")
    threaded = report.qualitative_report(load_net_file(path), max_states=2_000_000).figures
    monkeypatch.setenv("RTM_THREADS", "1")
    serial = report.qualitative_report(load_net_file(path), max_states=2_000_000).figures
    assert threaded == serial and threaded["bounded"] is False
    (early,) = started[:1]
    assert early.threaded
    with pytest.raises(report._CalledOff):
        early.result()


def test_a_large_graph_takes_the_threaded_path_at_the_default_threshold(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # 59,049 markings and over 65,536 edges: the components go aside unasked
    path = reference("mcc", "Philosophers-PT-000010.pnml")
    serial, _ = _report(path, monkeypatch, threads=False, max_states=100_000)
    threaded, parts = _report(path, monkeypatch, threads=True, max_states=100_000)
    assert threaded == serial
    edges = json.loads(serial)["coverability_nodes"] - 1  # 1 + |E| on a bounded net
    assert edges >= report.PARALLEL_EDGES
    assert any(p.threaded for p in parts)


def test_threads_follow_the_setting_the_cores_and_the_load(monkeypatch: pytest.MonkeyPatch) -> None:
    from backend.analysis.parallel import threads_allowed

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    monkeypatch.delenv("RTM_THREADS", raising=False)
    monkeypatch.setattr(os, "getloadavg", lambda: (0.3, 0.3, 0.3))
    assert threads_allowed()  # a core to spare
    monkeypatch.setattr(os, "getloadavg", lambda: (1.7, 0.3, 0.3))
    assert not threads_allowed()  # both taken: one after the other is faster
    monkeypatch.setenv("RTM_THREADS", "2")
    assert threads_allowed()  # asked for, whatever the load
    monkeypatch.setenv("RTM_THREADS", "1")
    assert not threads_allowed()
    monkeypatch.setenv("RTM_THREADS", "2")
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0}, raising=False)
    assert not threads_allowed()  # one core: nothing to run beside

"""The search ``rtm analyze`` starts before the document layer loads
(:mod:`backend.analysis.early_search`): it compiles a file's net exactly as
the document layer does, its result stands in for the report's own search
only when it ran on the same net and limit, and it loads no pydantic.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from backend.analysis import early_search, report
from backend.petri import CompiledNet, NetDocument
from backend.petri.io import load_net_file, save_net_file
from tests.analysis.reach_netgen import philosophers
from tests.conftest import ROOT, make_net, reference, rtm_cli, run_python

SOURCES = [
    reference("mcc", "Philosophers-PT-000005.pnml"),
    reference("mcc", "Dekker-PT-010.pnml"),
    reference("pipe", "Courier_Protocol.xml"),
    reference("woped", "Mailbox.pnml"),  # unbounded: the search is called off
    ROOT / "nets" / "examples" / "puma_pick_and_place.json",
    ROOT / "nets" / "examples" / "producer_consumer.json",
]


@pytest.fixture
def threads(monkeypatch: pytest.MonkeyPatch) -> None:
    """A thread for the early search whatever the load of the machine."""
    monkeypatch.setenv("RTM_THREADS", "2")


def _as_json(source: Path, folder: Path) -> Path:
    """The net of ``source`` (any format) written as a JSON net document."""
    out = folder / f"{source.stem}.json"
    save_net_file(load_net_file(source), out)
    return out


def _figures(doc: NetDocument, **kw) -> str:
    return json.dumps(report.qualitative_report(doc, **kw).figures, sort_keys=True)


@pytest.mark.parametrize("source", SOURCES, ids=lambda p: p.name)
def test_the_early_search_stands_in_for_the_reports_own(
    source: Path, tmp_path: Path, threads: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = _as_json(source, tmp_path)
    doc = load_net_file(path)
    started = early_search.start(str(path), max_states=20_000)
    assert started is not None
    # compiled from the raw file exactly as from the validated document
    assert early_search._same_net(started.net, CompiledNet.from_net(doc.net))
    used: list[bool] = []
    result_for = early_search.EarlySearch.result_for

    def spy(self, net, max_states):
        out = result_for(self, net, max_states)
        used.append(out is not None)
        return out

    monkeypatch.setattr(early_search.EarlySearch, "result_for", spy)
    with_early = _figures(doc, max_states=20_000, started=started)
    monkeypatch.setenv("RTM_THREADS", "1")
    assert with_early == _figures(doc, max_states=20_000)
    if json.loads(with_early)["bounded"] is False:
        assert used == [] and started._called_off.is_set()  # the tree decided: no search
    else:
        assert used == [True]


def _philosophers_doc(n: int) -> NetDocument:
    return NetDocument(name=f"philo{n}", net=philosophers(n))


def test_a_search_of_another_net_or_limit_is_dropped(tmp_path: Path, threads: None) -> None:
    path = tmp_path / "philo3.json"
    save_net_file(_philosophers_doc(3), path)
    other = _philosophers_doc(4)
    started = early_search.start(str(path), max_states=1_000)
    assert started is not None
    # another net: its own search, figures as without the early one
    assert (
        json.loads(_figures(other, max_states=1_000, started=started))["reachable_markings"] == 81
    )
    assert started._called_off.is_set()
    # the same net under another limit: dropped too (its partial graph would differ)
    doc = load_net_file(path)
    again = early_search.start(str(path), max_states=1_000)
    assert again is not None and again.result_for(CompiledNet.from_net(doc.net), 5) is None
    partial = json.loads(_figures(doc, max_states=5, started=early_search.start(str(path), 1_000)))
    assert partial["partial"] is True and partial["explored_markings"] == 5


def test_weights_inhibitors_and_capacities_compile_alike(tmp_path: Path, threads: None) -> None:
    net = make_net(
        {"a": 3, "b": 0, "c": 1},
        {"t": ({"a": 2}, {"b": 1}), "u": ({"b": 1}, {"a": 2}), "v": ({"c": 1}, {"b": 3})},
        capacity={"b": 4},
        inhibitors={"v": {"a": 3}},
    )
    path = tmp_path / "weights.json"
    save_net_file(NetDocument(name="w", net=net), path)
    started = early_search.start(str(path))
    assert started is not None
    cn = CompiledNet.from_net(net)
    assert early_search._same_net(started.net, cn)
    ss = started.result_for(cn, early_search.MAX_STATES)
    assert ss is not None and ss.complete
    own = report.explore(cn)
    assert (ss.n_states, ss.n_edges) == (own.n_states, own.n_edges)
    assert (ss.dst == own.dst).all() and (ss.transition == own.transition).all()


@pytest.mark.parametrize(
    "text",
    [
        "<pnml/>",  # PNML: read by the document layer
        "{not json",
        '{"format": "other", "net": {}}',
        '{"net": {"places": [{"id": "p", "initial_tokens": true}]}}',  # a bool is no count
        '{"net": {"places": [{"id": "p", "initial_tokens": 1.0}]}}',
        '{"net": {"places": [{"id": "p", "initial_tokens": -1}]}}',
        '{"net": {"places": [{"id": "p", "initial_tokens": 2, "capacity": 1}]}}',
        '{"net": {"places": [{"id": "p"}, {"id": "p"}]}}',
        '{"net": {"places": [{"id": 7}]}}',  # an id is a string
        '{"net": {"places": [{"id": "p", "initial_tokens": "1"}]}}',
        '{"net": {"places": [{"id": "p"}], "transitions": [{"id": "t"}],'
        ' "arcs": [{"source": "t", "target": "q"}]}}',  # an end that is no element
        '{"net": {"places": [{"id": "p"}], "transitions": [{"id": "t"}],'
        ' "arcs": [{"source": "p", "target": "t", "kind": "reset"}]}}',
    ],
)
def test_files_the_early_reader_is_not_sure_of_are_left_to_the_document_layer(
    text: str, tmp_path: Path, threads: None
) -> None:
    path = tmp_path / "net.json"
    path.write_text(text)
    assert early_search.start(str(path)) is None


def test_only_plain_command_lines_start_a_search(tmp_path: Path, threads: None) -> None:
    path = tmp_path / "philo2.json"
    save_net_file(_philosophers_doc(2), path)
    f = str(path)
    for argv, limit in (
        ([f], early_search.MAX_STATES),
        ([f, "--json"], early_search.MAX_STATES),
        (["--json", f, "--max-states", "70"], 70),
        ([f, "--max-states=70"], 70),
    ):
        started = early_search.from_argv(argv)
        assert started is not None and started.max_states == limit, argv
    for argv in (
        [],
        [f, f],
        [f, "--graph", "out.dot"],
        [f, "--max-states", "0"],
        [f, "--max-states", "many"],
        [f, "--max-states", "\u00b2"],  # a digit to str.isdigit, not to int()
        [f, "--max-states", "9" * 5000],  # past int()'s digit limit
        [f, "--max-states"],
        [f, "--max-st", "70"],  # argparse's abbreviation: left to argparse
        [str(tmp_path / "missing.json")],
    ):
        assert early_search.from_argv(argv) is None, argv


def test_no_early_search_of_a_large_file(
    tmp_path: Path, threads: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "philo2.json"
    save_net_file(_philosophers_doc(2), path)
    monkeypatch.setattr(early_search, "EARLY_BYTES", path.stat().st_size - 1)
    assert early_search.start(str(path)) is None
    monkeypatch.setattr(early_search, "EARLY_BYTES", path.stat().st_size)
    assert early_search.start(str(path)) is not None


def test_no_early_search_without_a_second_core(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "philo2.json"
    save_net_file(_philosophers_doc(2), path)
    monkeypatch.setenv("RTM_THREADS", "1")
    assert early_search.start(str(path)) is None


def test_the_early_search_loads_no_document_layer(tmp_path: Path) -> None:
    path = tmp_path / "philo4.json"
    save_net_file(_philosophers_doc(4), path)
    code = (
        "import sys\n"
        "from backend.analysis import early_search\n"
        f"s = early_search.start({str(path)!r})\n"
        "ss = s.result_for(s.net, s.max_states)\n"
        "heavy = [m for m in ('pydantic', 'backend.petri.net', 'scipy', 'numba') if m in sys.modules]\n"
        "print(ss.n_states, heavy)\n"
    )
    done = run_python("-c", code, env={"RTM_THREADS": "2"})
    assert done.returncode == 0, done.stderr
    assert done.stdout.split(maxsplit=1) == ["81", "[]\n"]


def test_the_command_prints_the_same_report_with_and_without_it(tmp_path: Path) -> None:
    path = tmp_path / "philo5.json"
    save_net_file(_philosophers_doc(5), path)
    runs = {
        threads: rtm_cli("analyze", str(path), "--json", env={"RTM_THREADS": threads})
        for threads in ("1", "2")
    }
    for done in runs.values():
        assert done.returncode == 0, done.stderr
    assert runs["1"].stdout == runs["2"].stdout
    assert json.loads(runs["2"].stdout)["reachable_markings"] == 3**5

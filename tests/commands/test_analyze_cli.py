"""``rtm analyze``: the JSON contract, exit codes, and figures checked by
independent means (closed forms, a plain-Python search written here)."""

from __future__ import annotations

import json
import subprocess
import sys
from collections import deque
from pathlib import Path

import pytest

from backend.cli import main
from backend.petri import Marking, enabled_transitions, fire
from backend.petri.io import load_net_file
from tests.conftest import REFERENCE, ROOT, rtm_cli

EXAMPLES = ROOT / "nets" / "examples"

REQUIRED_KEYS = {
    "places",
    "transitions",
    "bounded",
    "safe",
    "place_bounds",
    "max_tokens_in_marking",
    "reachable_markings",
    "deadlock_markings",
    "deadlock_trace",
    "transition_liveness",
    "live",
    "reversible",
    "home_markings",
    "coverability_nodes",
    "omega_places",
    "p_semiflows",
    "t_semiflows",
    "conflicts",
}


def _reference(sub: str, name: str) -> Path:
    path = REFERENCE / sub / name
    if not REFERENCE.is_dir():
        pytest.fail(f"the reference nets are missing: expected them in {REFERENCE}")
    return path


def analyze(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, dict]:
    code = main(["analyze", *args, "--json"])
    out = capsys.readouterr().out
    return code, json.loads(out)


def plain_bfs(path: Path, limit: int = 200_000) -> tuple[set[Marking], int, int]:
    """The test's own search with the reference firing rule: (markings, edges, dead)."""
    net = load_net_file(path).net
    m0 = Marking(net.initial_marking())
    seen, queue, edges, dead = {m0}, deque([m0]), 0, 0
    while queue:
        m = queue.popleft()
        enabled = enabled_transitions(net, m)
        dead += not enabled
        for t in enabled:
            edges += 1
            m2 = fire(net, m, t)
            if m2 not in seen:
                seen.add(m2)
                queue.append(m2)
                assert len(seen) <= limit
    return seen, edges, dead


def test_json_has_the_contract_keys_and_ids_from_the_file(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, r = analyze(capsys, str(EXAMPLES / "mutex.json"))
    assert code == 0
    assert set(r) >= REQUIRED_KEYS
    doc = load_net_file(EXAMPLES / "mutex.json")
    assert set(r["place_bounds"]) == set(doc.net.place_ids)
    assert set(r["transition_liveness"]) == set(doc.net.transition_ids)
    assert r["partial"] is False


def test_dining_philosophers_closed_form(capsys: pytest.CaptureFixture[str]) -> None:
    code, r = analyze(capsys, str(EXAMPLES / "dining_philosophers_5.json"))
    assert code == 0
    assert r["reachable_markings"] == 3**5
    assert r["bounded"] and r["safe"]
    # the two deadlocks: everybody holds the left fork, or everybody the right one
    assert r["deadlock_markings"] == 2
    assert r["live"] is False and r["reversible"] is False and r["home_markings"] == 0
    net = load_net_file(EXAMPLES / "dining_philosophers_5.json").net
    m = Marking(net.initial_marking())
    for t in r["deadlock_trace"]:
        m = fire(net, m, t)
    assert enabled_transitions(net, m) == []
    # one P-semiflow per philosopher and one per fork
    assert len(r["p_semiflows"]) == 10
    seen, edges, dead = plain_bfs(EXAMPLES / "dining_philosophers_5.json")
    assert len(seen) == r["reachable_markings"] and dead == r["deadlock_markings"]
    assert r["coverability_nodes"] == 1 + edges


def test_mutex_is_live_safe_and_reversible(capsys: pytest.CaptureFixture[str]) -> None:
    _, r = analyze(capsys, str(EXAMPLES / "mutex.json"))
    assert (r["live"], r["safe"], r["reversible"]) == (True, True, True)
    assert r["home_markings"] == r["reachable_markings"] == 8
    assert set(r["transition_liveness"].values()) == {"live"}
    assert {frozenset(f.items()) for f in r["p_semiflows"]} >= {
        frozenset({"cs1": 1, "cs2": 1, "mutex": 1}.items())
    }


def test_puma_task_reaches_its_goal_and_conflicts_are_exclusive(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, r = analyze(capsys, str(EXAMPLES / "puma_pick_and_place.json"))
    assert code == 0
    assert r["bounded"] and r["safe"]
    assert r["deadlock_markings"] == 1  # the goal marking: object placed, robot home
    assert r["deadlock_trace"][-1] == "t_homed"
    assert all(c["exclusive"] for c in r["conflicts"])
    assert r["reversible"] is False


def test_an_unbounded_net_has_omega_places(capsys: pytest.CaptureFixture[str]) -> None:
    code, r = analyze(capsys, str(_reference("woped", "MailboxUnbounded.pnml")))
    assert code == 0
    assert r["bounded"] is False and r["safe"] is False
    assert r["omega_places"]
    assert all(r["place_bounds"][p] == "omega" for p in r["omega_places"])
    assert r["reachable_markings"] is None and r["max_tokens_in_marking"] == "omega"


def test_state_limit_gives_exit_3_with_partial_figures(capsys: pytest.CaptureFixture[str]) -> None:
    code, r = analyze(capsys, str(EXAMPLES / "dining_philosophers_5.json"), "--max-states", "50")
    assert code == 3
    assert r["partial"] is True
    assert r["reachable_markings"] is None
    assert any("state limit" in n for n in r["notes"])


def test_bad_inputs_exit_2_with_a_message(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["analyze", str(tmp_path / "missing.pnml")]) == 2
    assert "no such file" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text('{"net": {"places": [{"id": "p"}], "arcs": [{"source": "p", "target": "t"}]}}')
    assert main(["analyze", str(bad)]) == 2
    assert "arc p->t: target 't' does not exist" in capsys.readouterr().err
    xml = tmp_path / "bad.pnml"
    xml.write_text("<pnml><net id='n'><place id='p'/>")
    assert main(["analyze", str(xml)]) == 2
    assert "XML" in capsys.readouterr().err
    assert main(["analyze", str(EXAMPLES / "mutex.json"), "--max-states", "0"]) == 2
    with pytest.raises(SystemExit) as info:
        main(["analyze"])
    assert info.value.code == 2


def test_human_output_and_progress_run_as_a_real_process(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "backend.cli", "analyze", str(EXAMPLES / "producer_consumer.json")],
        capture_output=True,
        text=True,
        env={"RTM_PROGRESS": "1", "PATH": ""},
        cwd=ROOT,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert "reachable         16" in proc.stdout
    assert "[rtm]" in proc.stderr  # the progress line goes to stderr, never stdout
    assert "[rtm]" not in proc.stdout


def test_a_real_process_ends_with_the_whole_json_and_its_exit_code() -> None:
    # The program ends with os._exit after flushing: nothing may be lost.
    proc = rtm_cli(
        "analyze", str(EXAMPLES / "dining_philosophers_5.json"), "--max-states", "50", "--json"
    )
    assert proc.returncode == 3, proc.stderr
    r = json.loads(proc.stdout)
    assert r["partial"] is True and r["explored_markings"] == 50
    proc = rtm_cli("analyze", str(EXAMPLES / "mutex.json"), "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["reachable_markings"] == 8


SMALL_REFERENCE = [
    ("mcc", "Dekker-PT-010.pnml"),
    ("mcc", "Philosophers-PT-000005.pnml"),
    ("mcc", "TokenRing-PT-005.pnml"),
    ("mcc", "SharedMemory-PT-000005.pnml"),
    ("mcc", "CircadianClock-PT-000001.pnml"),
    ("mcc", "ResAllocation-PT-R003C002.pnml"),
    ("mcc", "DrinkVendingMachine-PT-02.pnml"),
    ("pipe", "Producer_Consumer.xml"),
    ("pipe", "Dining_philosophers.xml"),
    ("pipe", "gspn1.xml"),
    ("woped", "MailboxBounded.pnml"),
]


@pytest.mark.parametrize(("sub", "name"), SMALL_REFERENCE, ids=[n for _, n in SMALL_REFERENCE])
def test_reference_nets_agree_with_a_plain_search(
    capsys: pytest.CaptureFixture[str], sub: str, name: str
) -> None:
    path = _reference(sub, name)
    code, r = analyze(capsys, str(path), "--max-states", "300000")
    assert code == 0
    seen, edges, dead = plain_bfs(path)
    assert r["reachable_markings"] == len(seen)
    assert r["deadlock_markings"] == dead
    assert r["coverability_nodes"] == 1 + edges
    bounds = {p: max(m[p] for m in seen) for p in r["place_bounds"]}
    assert r["place_bounds"] == bounds
    assert r["safe"] == all(b <= 1 for b in bounds.values())


def test_fig1a_join_is_not_reported_as_a_non_exclusive_conflict(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """The paper's Fig. 1 a): p4 feeds the joins t4 (p4, p5, p6) and t6 (p4,
    p7), but p5, p6 come only from t3 [e] and p7 only from t5 [not e], and
    p3 fires one of them once (P-semiflow), so t4 and t6 are never enabled
    together. The report used the structural check only and called the
    paper's own net non-deterministic."""
    assert main(["analyze", str(ROOT / "nets" / "examples" / "fig1a.json"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    got = {c["place"]: (c["transitions"], c["exclusive"]) for c in out["conflicts"]}
    assert got == {"p3": (["t3", "t5"], True), "p4": (["t4", "t6"], True)}
    # an effective conflict stays reported, with a reachable marking enabling both
    assert main(["analyze", str(ROOT / "nets" / "examples" / "mutex.json"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    (c,) = [c for c in out["conflicts"] if c["place"] == "mutex"]
    assert not c["exclusive"] and c["witness"]["marking"]["mutex"] == 1

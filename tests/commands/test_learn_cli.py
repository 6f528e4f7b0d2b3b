"""``rtm learn``: learning curves in JSON, determinism by seed, convergence to
the action of minimum J computed here from the net file, state files, bad input."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from backend.cli import main
from backend.learning.automaton import LearningState
from backend.petri.io import load_net_file

ROOT = Path(__file__).resolve().parents[2]
FIG1A = ROOT / "nets" / "examples" / "fig1a.json"
PUMA = ROOT / "nets" / "examples" / "puma_pick_and_place.json"


def learn(capsys: pytest.CaptureFixture[str], *argv: str) -> dict:  # type: ignore[type-arg]
    assert main(["learn", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_curves_and_final_choice_on_the_puma_net(capsys: pytest.CaptureFixture[str]) -> None:
    out = learn(capsys, str(PUMA), "--episodes", "3000", "--seed", "4")
    doc = load_net_file(PUMA)
    rho = 1 / max(a.cost for t in doc.interpretation.primitive_tasks for a in t.actions)
    assert out["rho"] == pytest.approx(rho)
    locate = next(t for t in doc.interpretation.primitive_tasks if t.place == "locate")
    js = {a.name: 1 - a.reliability + rho * a.cost for a in locate.actions}
    entry = out["tasks"]["locate"]
    assert entry["optimal"] == min(js, key=js.__getitem__)
    assert entry["final_choice"] == entry["optimal"]
    curves = entry["curves"]
    assert [c["episode"] for c in curves] == list(range(1, 3001))
    for c in curves:
        assert set(c["probabilities"]) == set(js)
        assert math.fsum(c["probabilities"].values()) == pytest.approx(1.0, abs=1e-12)
    assert curves[-1]["probabilities"] == entry["final"]["probabilities"]
    assert sum(entry["final"]["trials"].values()) == 3000


def test_same_seed_same_output_other_seed_differs(capsys: pytest.CaptureFixture[str]) -> None:
    a = learn(capsys, str(FIG1A), "--episodes", "100", "--seed", "9")
    b = learn(capsys, str(FIG1A), "--episodes", "100", "--seed", "9")
    c = learn(capsys, str(FIG1A), "--episodes", "100", "--seed", "10")
    assert a == b
    assert a["tasks"] != c["tasks"]


def test_every_thins_the_curves_and_keeps_the_last(capsys: pytest.CaptureFixture[str]) -> None:
    out = learn(capsys, str(FIG1A), "--episodes", "25", "--seed", "1", "--every", "10")
    assert [c["episode"] for c in out["tasks"]["p2"]["curves"]] == [10, 20, 25]


def test_state_is_saved_and_resumed(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    state = tmp_path / "s.json"
    learn(capsys, str(FIG1A), "--episodes", "40", "--seed", "2", "--save-state", str(state))
    first = LearningState.from_dict(json.loads(state.read_text()))
    assert sum(first["p2"].trials) == 40
    learn(
        capsys,
        str(FIG1A),
        "--episodes",
        "10",
        "--seed",
        "3",
        "--state",
        str(state),
        "--save-state",
        str(state),
    )
    second = LearningState.from_dict(json.loads(state.read_text()))
    assert sum(second["p2"].trials) == 50
    assert not (tmp_path / "s.json.tmp").exists()


def test_q_learning_option_reports_decision_points(capsys: pytest.CaptureFixture[str]) -> None:
    out = learn(capsys, str(PUMA), "--episodes", "1", "--seed", "1", "--q-episodes", "50")
    q = out["q_learning"]
    assert q["episodes"] == 50
    assert 0.0 <= q["success_rate"] <= 1.0
    # Every reported decision point is a place with two or more output transitions.
    doc = load_net_file(PUMA)
    for d in q["decision_points"]:
        assert set(d["transitions"]) == set(doc.net.output_transitions(d["place"]))
        assert len(d["transitions"]) >= 2


def test_text_output(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["learn", str(FIG1A), "--episodes", "20", "--seed", "0"]) == 0
    out = capsys.readouterr().out
    assert "final choice" in out and "p2:" in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--episodes", "5", "--seed", "1", "--rho", "-1"], "--rho must be a finite number >= 0"),
        (["--episodes", "-3", "--seed", "1"], "--episodes must be an integer in [1, 100000]"),
        (["--episodes", "5", "--seed", "1", "--exploration", "-1"], "--exploration must be"),
        (["--episodes", "5", "--seed", "1", "--every", "0"], "--every must be at least 1"),
        (["--episodes", "5", "--seed", "1", "--state", "/nonexistent.json"], "no such file"),
    ],
)
def test_bad_options_exit_2(
    capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    assert main(["learn", str(FIG1A), *argv]) == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv",
    [
        ["--episodes", "x", "--seed", "1"],
        ["--seed", "1"],
        ["--episodes", "3", "--seed", "1", "--error-share", "2"],
    ],
)
def test_bad_arguments_are_usage_errors(
    capsys: pytest.CaptureFixture[str], argv: list[str]
) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["learn", str(FIG1A), *argv])
    assert exc.value.code == 2
    assert "rtm: error:" in capsys.readouterr().err


def test_bad_table_and_mismatched_state(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    data = json.loads(FIG1A.read_text())
    data["interpretation"]["primitive_tasks"][2]["required_reliability"] = None
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    assert main(["learn", str(bad), "--episodes", "5", "--seed", "1"]) == 2
    assert "locate_avg1 of p3: has a trial table" in capsys.readouterr().err
    state = tmp_path / "s.json"
    learn(capsys, str(FIG1A), "--episodes", "5", "--seed", "1", "--save-state", str(state))
    saved = json.loads(state.read_text())
    saved["tasks"]["p2"]["actions"][0]["name"] = "other"
    state.write_text(json.dumps(saved))
    assert main(["learn", str(FIG1A), "--episodes", "5", "--seed", "1", "--state", str(state)]) == 2
    assert (
        "learning state of p2: actions other, grasp_careful do not match" in capsys.readouterr().err
    )


def test_state_of_another_net_is_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """A state whose tasks the net does not have (Fig. 1 a)'s p1..p8 given to
    the Puma net) used to be ignored silently: every task started afresh and
    --save-state wrote a state that had lost the file's tasks."""
    state = tmp_path / "fig1a.json"
    learn(capsys, str(FIG1A), "--episodes", "5", "--seed", "1", "--save-state", str(state))
    out = tmp_path / "out.json"
    argv = ["learn", str(PUMA), "--episodes", "5", "--seed", "1", "--state", str(state)]
    assert main([*argv, "--save-state", str(out)]) == 2
    err = capsys.readouterr().err
    assert "learning state" in err and "p1" in err and "not a primitive task" in err
    assert not out.exists()


def test_resuming_with_another_rho_is_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """The resumed learners keep the rho of eq. (9) they were saved with
    (1/max C = 1/4 on Fig. 1 a)), while the output used to print the --rho
    given and rank the actions' J with it: two figures for one run."""
    state = tmp_path / "s.json"
    learn(capsys, str(FIG1A), "--episodes", "5", "--seed", "1", "--save-state", str(state))
    argv = ["learn", str(FIG1A), "--episodes", "5", "--seed", "1", "--state", str(state)]
    assert main([*argv, "--rho", "1"]) == 2
    err = capsys.readouterr().err
    assert "learning state of p1" in err and "rho 0.25" in err and "rho 1" in err
    out = learn(capsys, *argv[1:], "--rho", "0.25")  # the state's own rho: fine
    assert out["rho"] == 0.25


def test_resuming_after_the_costs_changed_is_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    state = tmp_path / "s.json"
    learn(capsys, str(FIG1A), "--episodes", "5", "--seed", "1", "--save-state", str(state))
    doc = json.loads(FIG1A.read_text())
    p2 = next(t for t in doc["interpretation"]["primitive_tasks"] if t["place"] == "p2")
    p2["actions"][0]["cost"] = 2.5  # grasp_fast 2 -> 2.5 (max C stays 4: same rho)
    net = tmp_path / "edited.json"
    net.write_text(json.dumps(doc))
    argv = ["learn", str(net), "--episodes", "5", "--seed", "1", "--state", str(state)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "learning state of p2" in err and "cost" in err

"""``rtm evaluate``: the JSON contract on the paper's Fig. 1 net, figures
recomputed here from the net file by eqs. (5)-(7), and bad input."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from backend.cli import main
from backend.petri.io import load_net_file

ROOT = Path(__file__).resolve().parents[2]
FIG1A = ROOT / "nets" / "examples" / "fig1a.json"
PUMA = ROOT / "nets" / "examples" / "puma_pick_and_place.json"


def run_json(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, dict]:  # type: ignore[type-arg]
    code = main(["evaluate", *argv, "--json"])
    out = capsys.readouterr().out
    return code, json.loads(out)


def action_figures_by_hand(path: Path) -> dict[str, list[tuple[float, float]]]:
    """Per task, (R, C) of each action: its own figures, or those of f* found
    by a scan of the trial table (eq. (2)) -- written out here again."""
    doc = load_net_file(path)
    out = {}
    for task in doc.interpretation.primitive_tasks:
        figs = []
        for a in task.actions:
            if a.trials:
                ok = [t for t in a.trials if t.reliability >= task.required_reliability]
                f = sorted(ok, key=lambda t: (t.reliability, t.cost))[0]
                figs.append((f.reliability, f.cost))
            else:
                figs.append((a.reliability, a.cost))
        out[task.place] = figs
    return out


def best_figures(path: Path, rho: float) -> dict[str, tuple[float, float]]:
    return {
        p: min(figs, key=lambda rc: 1 - rc[0] + rho * rc[1])
        for p, figs in action_figures_by_hand(path).items()
    }


def test_fig1_strings_with_r_c_j_and_the_best(capsys: pytest.CaptureFixture[str]) -> None:
    code, out = run_json(capsys, str(FIG1A))
    assert code == 0
    max_c = max(c for figs in action_figures_by_hand(FIG1A).values() for _, c in figs)
    assert out["rho"] == pytest.approx(1 / max_c)
    f = best_figures(FIG1A, out["rho"])
    r, c = ({p: v[i] for p, v in f.items()} for i in (0, 1))
    c9 = max((c["p2"] + c["p4"]) / 2, (c["p3"] + max(c["p5"], c["p6"])) / 2)
    c10 = max((c["p2"] + c["p4"]) / 2, (c["p3"] + c["p7"]) / 2)
    r9 = math.prod(r[p] for p in ("p2", "p4", "p3", "p5", "p6"))
    r10 = math.prod(r[p] for p in ("p2", "p4", "p3", "p7"))
    expected = {
        "p1 ((p2 p4) || (p3 (p5 || p6))) p8": (
            r["p1"] * r9 * r["p8"],
            (c["p1"] + c9 + c["p8"]) / 3,
        ),
        "p1 ((p2 p4) || (p3 p7)) p8": (r["p1"] * r10 * r["p8"], (c["p1"] + c10 + c["p8"]) / 3),
    }
    got = {s["string"]: s for s in out["strings"]}
    assert set(got) == set(expected)
    for text, (rr, cc) in expected.items():
        assert got[text]["R"] == pytest.approx(rr)
        assert got[text]["C"] == pytest.approx(cc)
        assert got[text]["J"] == pytest.approx(1 - rr + out["rho"] * cc)
        assert got[text]["truncated"] is False
    best = min(expected, key=lambda s: 1 - expected[s][0] + out["rho"] * expected[s][1])
    assert out["best"]["string"] == best
    assert out["macros"] == {
        "p9": {"condition": "e", "string": "(p2 p4) || (p3 (p5 || p6))"},
        "p10": {"condition": "not e", "string": "(p2 p4) || (p3 p7)"},
    }


def test_rho_and_cycle_bound_options(capsys: pytest.CaptureFixture[str]) -> None:
    code, out = run_json(capsys, str(FIG1A), "--rho", "0")
    assert code == 0 and out["rho"] == 0
    assert all(s["J"] == pytest.approx(1 - s["R"]) for s in out["strings"])
    _, b0 = run_json(capsys, str(PUMA), "--cycle-bound", "0")
    _, b1 = run_json(capsys, str(PUMA), "--cycle-bound", "1")
    assert len(b1["strings"]) > len(b0["strings"])
    assert any(s["truncated"] for s in b0["strings"])
    # The error-free string has no cycle: it is there with any bound.
    assert "locate approach grasp transport release home" in {
        s["string"] for s in b0["strings"] if not s["truncated"]
    }


def test_string_limit_exits_3_with_a_partial_list(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["evaluate", str(PUMA), "--json", "--max-strings", "3"])
    out = json.loads(capsys.readouterr().out)
    assert code == 3 and out["limit_reached"] and len(out["strings"]) == 3


def test_learned_policy_from_a_saved_state(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    state = tmp_path / "state.json"
    assert (
        main(
            [
                "learn",
                str(FIG1A),
                "--episodes",
                "50",
                "--seed",
                "1",
                "--save-state",
                str(state),
                "--json",
            ]
        )
        == 0
    )
    capsys.readouterr()
    code, out = run_json(capsys, str(FIG1A), "--policy", "learned", "--state", str(state))
    assert code == 0 and out["policy"] == "learned"
    saved = json.loads(state.read_text())
    doc = load_net_file(FIG1A)
    for task in doc.interpretation.primitive_tasks:
        p = {a["name"]: a["probability"] for a in saved["tasks"][task.place]["actions"]}
        figs = {a["name"]: (a["R"], a["C"]) for a in out["actions"][task.place]}
        assert out["tasks"][task.place]["R"] == pytest.approx(sum(p[n] * figs[n][0] for n in p))
        assert out["tasks"][task.place]["C"] == pytest.approx(sum(p[n] * figs[n][1] for n in p))


def test_text_output(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate", str(FIG1A)]) == 0
    out = capsys.readouterr().out
    assert "macro p9 [e] = (p2 p4) || (p3 (p5 || p6))" in out
    assert "best: p1 ((p2 p4) || (p3 (p5 || p6))) p8" in out


def _write(tmp_path: Path, name: str, doc: dict) -> str:  # type: ignore[type-arg]
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return str(path)


def _fig1_with(mutate) -> dict:  # type: ignore[no-untyped-def, type-arg]
    data = json.loads(FIG1A.read_text())
    mutate(data)
    return data


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (
            lambda d: d["interpretation"]["primitive_tasks"][2].update(required_reliability=None),
            "primitive action locate_avg1 of p3: has a trial table but its primitive task gives no required_reliability",
        ),
        (
            lambda d: d["interpretation"]["primitive_tasks"][2].update(required_reliability=0.99),
            "primitive action locate_avg1 of p3: no problem element meets R_d = 0.99",
        ),
        (
            lambda d: d["interpretation"]["primitive_tasks"][2]["actions"][0]["trials"].append(
                {"element": "image_a", "reliability": 0.9, "cost": 1.0}
            ),
            "problem element 'image_a' appears twice",
        ),
        (
            lambda d: d["interpretation"]["primitive_tasks"].pop(),
            "place p8: is a primitive-task place without primitive actions",
        ),
    ],
)
def test_bad_tables_exit_2_naming_the_element(
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    mutate,
    message: str,  # type: ignore[no-untyped-def]
) -> None:
    path = _write(tmp_path, "bad.json", _fig1_with(mutate))
    assert main(["evaluate", path, "--json"]) == 2
    captured = capsys.readouterr()
    assert message in captured.err and captured.out == ""


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--policy", "learned"], "--policy learned needs --state FILE"),
        (["--state", "x.json"], "--state is only used with --policy learned"),
        (["--rho", "-2"], "--rho must be a finite number >= 0"),
        (["--policy", "learned", "--state", "/nonexistent/state.json"], "no such file"),
    ],
)
def test_bad_options_exit_2(
    capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    assert main(["evaluate", str(FIG1A), *argv]) == 2
    assert message in capsys.readouterr().err


def test_bad_state_file_exit_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    bad = _write(
        tmp_path, "state.json", {"format": "rtm-learning-state", "version": 1, "tasks": {}}
    )
    assert main(["evaluate", str(FIG1A), "--policy", "learned", "--state", bad]) == 2
    assert "learned probabilities of p1: missing from the state" in capsys.readouterr().err
    (tmp_path / "junk.json").write_text("{not json")
    assert (
        main(
            ["evaluate", str(FIG1A), "--policy", "learned", "--state", str(tmp_path / "junk.json")]
        )
        == 2
    )
    assert "invalid JSON" in capsys.readouterr().err


def test_missing_file_and_negative_bound(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate", "/nonexistent/net.json"]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["evaluate", str(FIG1A), "--cycle-bound", "-1"]) == 2
    assert "--cycle-bound must be an integer in [0, 50], got -1" in capsys.readouterr().err


def test_tree_option_adds_the_structured_strings(capsys: pytest.CaptureFixture[str]) -> None:
    _, plain = run_json(capsys, str(FIG1A))
    assert "tree" not in plain["strings"][0]
    _, out = run_json(capsys, str(FIG1A), "--tree")
    tree = out["best"]["tree"]
    assert [item.get("symbol") or item.get("macro") for item in tree["seq"]] == ["p1", "p9", "p8"]
    body = tree["seq"][1]["body"]
    assert body == {
        "par": [
            {"seq": [{"symbol": "p2", "kind": "task"}, {"symbol": "p4", "kind": "task"}]},
            {
                "seq": [
                    {"symbol": "p3", "kind": "task"},
                    {"par": [{"symbol": "p5", "kind": "task"}, {"symbol": "p6", "kind": "task"}]},
                ]
            },
        ]
    }

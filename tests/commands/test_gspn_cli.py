"""`rtm gspn` and `rtm reliability` through backend.cli.main (and once as a
subprocess): JSON figures against closed forms, the PIPE reference nets with
rates against the simulator, exit codes 2 (bad input, timeless trap, no
steady state) and 3 (state limit)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from backend.analysis.gspn_model import build_model
from backend.analysis.simulate import simulate_steady
from backend.cli import main
from backend.petri.io import load_net_file
from tests.conftest import REFERENCE, run_python

PIPE = REFERENCE / "pipe"


def pipe(name: str) -> Path:
    path = PIPE / name
    if not path.exists():
        pytest.fail(f"reference nets missing: {path}")
    return path


def write_net(tmp_path: Path, places, transitions, timing, name: str = "net", **extra) -> Path:
    arcs = []
    for t, (ins, outs) in transitions.items():
        arcs += [{"source": p, "target": t} for p in ins]
        arcs += [{"source": t, "target": p} for p in outs]
    doc = {
        "net": {
            "places": [{"id": p, "initial_tokens": n} for p, n in places.items()],
            "transitions": [{"id": t} for t in transitions],
            "arcs": arcs,
        },
        "timing": {"transitions": timing},
        **extra,
    }
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(doc))
    return path


def mm1k(tmp_path: Path, lam: float = 1.0, mu: float = 2.0, k: int = 3) -> Path:
    return write_net(
        tmp_path,
        {"free": k, "queue": 0},
        {"arrive": (["free"], ["queue"]), "serve": (["queue"], ["free"])},
        {"arrive": {"rate_per_s": lam}, "serve": {"rate_per_s": mu}},
        name=f"mm1{k}",
    )


def run_json(capsys, *argv: str):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, (json.loads(out) if out.strip().startswith("{") else None), err


def test_gspn_json_matches_mm1k_closed_form(tmp_path, capsys):
    code, fig, _ = run_json(capsys, "gspn", str(mm1k(tmp_path)), "--json")
    assert code == 0
    p = 0.5 ** np.arange(4)
    p /= p.sum()
    assert fig["tangible_markings"] == 4
    assert fig["vanishing_markings"] == 0
    assert fig["mean_tokens"]["queue"] == pytest.approx(float(p @ np.arange(4)))
    assert fig["throughput"]["arrive"] == pytest.approx(1.0 * (1 - p[-1]))
    assert fig["residual"] < 1e-10


def test_gspn_human_output(tmp_path, capsys):
    assert main(["gspn", str(mm1k(tmp_path))]) == 0
    out = capsys.readouterr().out
    assert "4 tangible, 0 vanishing markings" in out
    assert "throughput" in out and "arrive" in out


def test_timeless_trap_exits_2_naming_markings(tmp_path, capsys):
    path = write_net(
        tmp_path,
        {"start": 1, "c": 0, "d": 0},
        {"go": (["start"], ["c"]), "cd": (["c"], ["d"]), "dc": (["d"], ["c"])},
        {"go": {"rate_per_s": 1.0}, "cd": {"kind": "immediate"}, "dc": {"kind": "immediate"}},
    )
    code, _, err = run_json(capsys, "gspn", str(path), "--json")
    assert code == 2
    assert "{c: 1}" in err and "{d: 1}" in err and "timeless trap" in err


def test_bad_inputs_exit_2(tmp_path, capsys):
    path = write_net(
        tmp_path, {"a": 1}, {"t": (["a"], ["a"])}, {"t": {"kind": "timed", "rate_per_s": 0}}
    )
    code, _, err = run_json(capsys, "gspn", str(path))
    assert code == 2 and "t" in err and "greater than 0" in err
    path = write_net(tmp_path, {"a": 1}, {"t": (["a"], ["a"])}, {})
    code, _, err = run_json(capsys, "gspn", str(path))
    assert code == 2 and "transition t: has no rate" in err
    code, _, err = run_json(capsys, "gspn", str(mm1k(tmp_path)), "--tol", "2")
    assert code == 2 and "--tol" in err
    code, _, err = run_json(capsys, "gspn", str(tmp_path / "missing.json"))
    assert code == 2 and "no such file" in err
    code, _, err = run_json(capsys, "reliability", str(mm1k(tmp_path)), "--success", "queue")
    assert code == 2 and "PLACE=VALUE" in err


def test_state_limit_exits_3(tmp_path, capsys):
    code, fig, _ = run_json(
        capsys, "gspn", str(mm1k(tmp_path, k=40)), "--json", "--max-states", "5"
    )
    assert code == 3
    assert fig == {"partial": True, "max_states": 5}


def test_pipe_gspn3_settles_in_a_looping_marking_and_has_a_completion_time(capsys):
    # {P2, P5} is left by T5 and T6 (rate 1 each) and both return to it through
    # immediate transitions: not absorbing (it was once refused as such) but a
    # closed class of its own, pi = 1 there (tests/analysis/test_gspn.py by hand).
    code, fig, _ = run_json(capsys, "gspn", str(pipe("gspn3.xml")), "--json")
    assert code == 0
    assert fig["mean_tokens"]["P2"] == pytest.approx(1.0)
    assert fig["mean_tokens"]["P5"] == pytest.approx(1.0)
    assert fig["throughput"]["T5"] == pytest.approx(1.0)
    code, fig, _ = run_json(
        capsys,
        "reliability",
        str(pipe("gspn3.xml")),
        "--success",
        "P2=1",
        "--deadline",
        "0",
        "2",
        "--json",
    )
    assert code == 0
    assert fig["p_success"] + fig["p_failure"] == pytest.approx(1.0)
    assert [c["t"] for c in fig["cdf"]] == [0.0, 2.0]
    assert 0 <= fig["cdf"][0]["p"] <= fig["cdf"][1]["p"] <= 1


def test_pipe_closed_forms(capsys):
    # ClassicGSPN: 2 tokens on a 3-place cycle, all rates 1: 6 equally likely markings.
    _, fig, _ = run_json(capsys, "gspn", str(pipe("ClassicGSPN.xml")), "--json")
    assert fig["tangible_markings"] == 6
    assert fig["mean_tokens"] == pytest.approx({"P0": 2 / 3, "P1": 2 / 3, "P2": 2 / 3})
    assert fig["throughput"]["T0"] == pytest.approx(0.5)
    # gspn2: tangible {P1}, {P2}; P1 -> P2 at 3 * 1/2, P2 -> P1 at 3 + 3 * 1/2.
    _, fig, _ = run_json(capsys, "gspn", str(pipe("gspn2.xml")), "--json")
    assert fig["tangible_markings"] == 2 and fig["vanishing_markings"] == 1
    assert fig["mean_tokens"]["P1"] == pytest.approx(4.5 / 6.0)
    assert fig["throughput"]["T0"] == pytest.approx(fig["throughput"]["T1"])


@pytest.mark.parametrize("name", ["gspn1.xml", "gspn2.xml", "ClassicGSPN.xml"])
def test_pipe_nets_analytic_vs_simulation(name, capsys):
    code, fig, _ = run_json(capsys, "gspn", str(pipe(name)), "--json")
    assert code == 0
    sim = simulate_steady(
        build_model(load_net_file(pipe(name))),
        8_000.0,
        np.random.default_rng(11),
        warmup=20.0,
        batches=40,
        confidence=0.999,
    )
    for p, v in fig["mean_tokens"].items():
        assert sim.mean_tokens[p].contains(v), (p, v, sim.mean_tokens[p])
    for t, v in fig["throughput"].items():
        assert sim.throughput[t].contains(v), (t, v, sim.throughput[t])


def test_reliability_json_sequential_closed_form(tmp_path, capsys):
    mu1, mu2 = 2.0, 0.5
    path = write_net(
        tmp_path,
        {"p1": 1, "p2": 0, "done": 0},
        {"t1": (["p1"], ["p2"]), "t2": (["p2"], ["done"])},
        {"t1": {"rate_per_s": mu1}, "t2": {"rate_per_s": mu2}},
        interpretation={"goal_marking": {"done": 1}},
    )
    code, fig, _ = run_json(
        capsys, "reliability", str(path), "--deadline", "1", "2", "--deadline", "4", "--json"
    )
    assert code == 0
    assert fig["p_success"] == pytest.approx(1.0)
    assert fig["p_failure"] == pytest.approx(0.0)
    assert fig["mean_time"] == pytest.approx(1 / mu1 + 1 / mu2)
    for c in fig["cdf"]:
        t = c["t"]
        ref = 1 - (mu2 * math.exp(-mu1 * t) - mu1 * math.exp(-mu2 * t)) / (mu2 - mu1)
        assert c["p"] == pytest.approx(ref, abs=1e-10)
    assert [c["t"] for c in fig["cdf"]] == [1.0, 2.0, 4.0]
    # Without a goal marking and without --success: exit 2 naming what is missing.
    code, _, err = run_json(capsys, "reliability", str(mm1k(tmp_path)), "--deadline", "1")
    assert code == 2 and "goal_marking" in err
    assert main(["reliability", str(path), "--deadline", "1"]) == 0
    assert "P(T <= 1)" in capsys.readouterr().out


def test_subprocess_round_trip(tmp_path):
    proc = run_python("-m", "backend.cli", "gspn", str(mm1k(tmp_path)), "--json", timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["tangible_markings"] == 4

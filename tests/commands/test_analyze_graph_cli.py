"""``rtm analyze NET --graph OUT``: the reachability graph as DOT or GraphML
(the same graph the API serves), and a bad file name as exit code 2."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import pytest

from backend.cli import main
from tests.conftest import REFERENCE

PHILOSOPHERS = REFERENCE / "mcc" / "Philosophers-PT-000005.pnml"


def test_graph_of_the_five_philosophers_as_dot_and_graphml(tmp_path, capsys):
    if not PHILOSOPHERS.exists():
        pytest.fail(f"reference net missing: {PHILOSOPHERS.resolve()}")
    assert main(["analyze", str(PHILOSOPHERS), "--json"]) == 0
    states = json.loads(capsys.readouterr().out)["reachable_markings"]
    dot = tmp_path / "phil.dot"
    assert main(["analyze", str(PHILOSOPHERS), "--json", "--graph", str(dot)]) == 0
    text = dot.read_text()
    assert text.startswith("digraph ") and text.rstrip().endswith("}")
    assert text.count(" [label=") - text.count(" -> ") == states  # node lines
    gml = tmp_path / "phil.graphml"
    assert main(["analyze", str(PHILOSOPHERS), "--graph", str(gml)]) == 0
    ns = {"g": "http://graphml.graphdrawing.org/xmlns"}
    root = ET.parse(gml).getroot()
    assert len(root.findall(".//g:node", ns)) == states
    assert len(root.findall(".//g:edge", ns)) == text.count(" -> ")


def test_a_graph_file_of_an_unknown_kind_is_exit_2(tmp_path, capsys):
    net = tmp_path / "n.json"
    net.write_text(
        json.dumps({"net": {"places": [{"id": "p", "initial_tokens": 1}], "transitions": []}})
    )
    assert main(["analyze", str(net), "--graph", str(tmp_path / "g.png")]) == 2
    assert "--graph" in capsys.readouterr().err
    assert not (tmp_path / "g.png").exists()

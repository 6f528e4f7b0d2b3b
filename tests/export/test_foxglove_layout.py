"""docs/foxglove-puma-layout.json shows what a Puma run's MCAP recording holds:
every message path names a channel the recording writes (checked by reading
the channels back with the ``mcap`` reader), and the action timeline has a
row for every primitive task of the Puma net."""

from __future__ import annotations

import io
import json
import re
from pathlib import Path

from mcap.reader import make_reader

from backend.export import TraceSample, mcap_stream
from backend.petri.io import load_net_file

ROOT = Path(__file__).resolve().parents[2]
LAYOUT = ROOT / "docs" / "foxglove-puma-layout.json"
PUMA = ROOT / "nets" / "examples" / "puma_pick_and_place.json"


def _paths(node: object) -> list[str]:
    if isinstance(node, dict):
        found = [v for k, v in node.items() if k in ("value", "topicPath") and isinstance(v, str)]
        return found + [p for v in node.values() for p in _paths(v)]
    if isinstance(node, list):
        return [p for v in node for p in _paths(v)]
    return []


def test_every_layout_path_is_a_channel_of_a_puma_recording() -> None:
    layout = json.loads(LAYOUT.read_text(encoding="utf-8"))
    doc = load_net_file(PUMA)
    record = {"seq": 1, "t": 0.0, "type": "run_started", "t_unix_origin": 100.0,
              "marking": {"start": 1}, "run_id": "r", "net": "puma", "seed": 0}  # fmt: skip
    eye = [[1.0, 0, 0, 0.5], [0, 1.0, 0, 0], [0, 0, 1.0, 0.4], [0, 0, 0, 1.0]]
    sample = TraceSample(unix_s=99.0, t_s=0.0, q_rad=[0.0] * 6, qd_rad_s=[0.0] * 6,
                         frames={"tcp": eye, "box": eye})  # fmt: skip
    data = b"".join(mcap_stream([record], doc, robot=[sample]))
    summary = make_reader(io.BytesIO(data)).get_summary()
    assert summary is not None
    topics = {c.topic for c in summary.channels.values()}
    paths = _paths(layout["configById"])
    assert paths
    for path in paths:
        topic = re.match(r"(/[^.\[{]+)", path)
        assert topic is not None and topic.group(1) in topics, path
    timeline = layout["configById"]["StateTransitions!actions"]["paths"]
    shown = {p["value"].removeprefix("/rtm/task/").removesuffix(".label") for p in timeline}
    assert shown == {t.place for t in doc.interpretation.primitive_tasks}
    # the layout's panels are all placed in its split tree
    placed = set(re.findall(r'"([A-Za-z0-9]+![a-z]+)"', json.dumps(layout["layout"])))
    assert placed == set(layout["configById"])

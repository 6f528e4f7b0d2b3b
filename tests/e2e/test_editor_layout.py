"""The editor's automatic layout (frontend/src/core/elk_layout.js layoutNet,
the function Layout and opening a net without positions call) on every
reference net that comes without usable positions and on the generated
1,000-node Philosophers net (n = 100): the drawing, computed from the laid
out geometry alone (frontend/tests/layout_checks.mjs), has no two nodes
overlapping, no label over a node, no arc through a node other than its
ends, no arc through another node's label or through a weight the layout
placed (at least 90% of them: the rest found no free spot and keep their
default place), no weight over another label, and an aspect ratio within 3x
of the canvas's. Run in
node, one process for all nets (the ELK bundle compiles once)."""

from __future__ import annotations

import json

import pytest

from backend.petri.document import NetDocument, document_to_json
from backend.petri.errors import NetError
from backend.petri.io import load_net_file
from tests.analysis.reach_netgen import philosophers
from tests.conftest import run_node_module
from tests.e2e.conftest import REFERENCE

# The canvas of the editor in a 1400 x 900 window beside the side panel (tests/e2e/conftest.py).
CANVAS_ASPECT = 1.25

NODE_SCRIPT = """
import { createRequire } from 'node:module';
import { layoutNet, estimateWidth } from './frontend/src/core/elk_layout.js';
import { normalizeDocument, needsLayout } from './frontend/src/core/model.js';
import { arcPolyline, labelOffset } from './frontend/src/core/geometry.js';
import { weightAnchor } from './frontend/src/core/label_place.js';
import { drawing, problems } from './frontend/tests/layout_checks.mjs';
const ELK = createRequire(import.meta.url)('./frontend/vendor/elkjs/elk.bundled.js');
const elk = new ELK();
const { aspect, nets } = JSON.parse(await new Promise((r) => { let s = ''; process.stdin.on('data', (d) => (s += d)); process.stdin.on('end', () => r(s)); }));
const text = (t) => estimateWidth(t) - 4; // the text itself, without the padding the layout reserves
const out = {};
for (const [name, raw] of Object.entries(nets)) {
  const doc = normalizeDocument(raw);
  if (!needsLayout(doc)) continue;
  const laid = await layoutNet(elk, doc, { aspect });
  const kind = new Map([...doc.net.places.map((p) => [p.id, 'place']), ...doc.net.transitions.map((t) => [t.id, 'transition'])]);
  // A weight as the canvas writes it: from the middle of the drawn arc, by its offset, left-aligned.
  const weightAt = (a, pts) => {
    const at = weightAnchor(arcPolyline(kind.get(a.source), pts[0], kind.get(a.target), pts[pts.length - 1], pts.slice(1, -1)));
    const o = laid.labels[a.id];
    return o ? { x: at.x + o.x + text(String(a.weight)) / 2, y: at.y + o.y } : null;
  };
  const pr = problems(drawing(doc, laid, text, { labelOffsetOf: labelOffset, weightAnchor: weightAt }));
  const weighted = doc.net.arcs.filter((a) => a.weight > 1);
  out[name] = { ...pr, nodes: kind.size, weights: weighted.length, weightsPlaced: weighted.filter((a) => laid.labels[a.id]).length };
}
process.stdout.write(JSON.stringify(out));
"""


def _documents() -> dict[str, dict]:
    if not REFERENCE.is_dir():
        pytest.fail(f"reference nets missing: {REFERENCE.resolve()}")
    nets = {}
    for path in sorted(REFERENCE.rglob("*")):
        if path.suffix not in (".pnml", ".xml") or not path.is_file():
            continue
        try:
            nets[path.name] = json.loads(document_to_json(load_net_file(path)))
        except NetError:
            continue  # the coloured nets rtm refuses (tests/petri cover the message)
    big = NetDocument(name="Philosophers n=100", net=philosophers(100))
    nets["philosophers-100"] = json.loads(document_to_json(big))
    return nets


def _needs_layout(doc: dict) -> bool:
    """Independently of the editor: some node has no position, or most share one."""
    ids = [n["id"] for n in doc["net"]["places"] + doc["net"]["transitions"]]
    pos = doc.get("layout", {}).get("nodes", {})
    if any(i not in pos for i in ids):
        return True
    return len(ids) > 1 and len({(pos[i]["x"], pos[i]["y"]) for i in ids}) < len(ids) / 2


@pytest.mark.slow
def test_every_reference_net_without_positions_and_the_1000_node_net_are_laid_out_readably():
    nets = _documents()
    want = sorted(n for n, d in nets.items() if _needs_layout(d))
    got = run_node_module(NODE_SCRIPT, {"aspect": CANVAS_ASPECT, "nets": nets}, timeout=900)
    assert sorted(got) == want
    assert "RobotManipulation-PT-00001.pnml" in got and got["philosophers-100"]["nodes"] == 1000
    weights = 0
    for name, r in got.items():
        for check in (
            "overlaps",
            "labelOverNode",
            "arcThroughNode",
            "arcThroughLabel",
            "labelOverLabel",
        ):
            assert r[check] == [], f"{name}: {r[check][:5]}"
        assert CANVAS_ASPECT / 3 <= r["aspect"] <= CANVAS_ASPECT * 3, (name, r["aspect"])
        # Where the search finds no free spot a weight keeps its default place (not checked);
        # on these nets that is rare.
        assert r["weightsPlaced"] >= 0.9 * r["weights"], (name, r["weightsPlaced"], r["weights"])
        weights += r["weightsPlaced"]
    assert weights > 100  # BridgeAndVehicles, DrinkVendingMachine, GPPP, PhaseVariation

"""Every bounded net in ../shared/reference/: its reachable-marking count
from ``explore`` confirmed by a second, independently written search (the
GSPN state-space generator, run on the net with every transition made timed).

Nets small enough for a plain-Python search are also checked against one in
tests/commands/test_analyze_cli.py and tests/analysis/test_reachability.py;
this test reaches the large ones (millions of markings) too.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from backend.analysis.coverability import coverability_tree
from backend.analysis.gspn_model import build_model
from backend.analysis.gspn_space import explore as gspn_explore
from backend.analysis.reachability import explore
from backend.petri import CompiledNet, NetError
from backend.petri.interpretation import Interpretation
from backend.petri.io import load_net_file
from backend.petri.timing import Timing, TransitionTiming
from tests.conftest import REFERENCE

LIMIT = 3_500_000


def _files() -> list[Path]:
    if not REFERENCE.is_dir():
        pytest.fail(f"the reference nets are missing: expected them in {REFERENCE}")
    # WoPeD's Mailbox, MailboxUnbounded and MinimalCoverabilitySet are
    # unbounded by construction (reference README); their omegas are checked
    # in tests/analysis/test_coverability.py and tests/commands/test_analyze_cli.py.
    unbounded = {"Mailbox.pnml", "MailboxUnbounded.pnml", "MinimalCoverabilitySet.pnml"}
    return sorted(
        p for p in REFERENCE.rglob("*") if p.suffix in (".pnml", ".xml") and p.name not in unbounded
    )


@pytest.mark.slow
@pytest.mark.parametrize("path", _files(), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_state_count_confirmed_by_a_second_search(path: Path) -> None:
    try:
        doc = load_net_file(path)
    except NetError as err:
        # PIPE's coloured nets may be refused, with a clear message
        assert "colour" in str(err).lower() and path.parent.name == "pipe", err
        return
    cn = CompiledNet.from_net(doc.net)
    ss = explore(cn, max_states=LIMIT)
    if not ss.complete:
        tree = coverability_tree(cn, max_nodes=200_000)
        assert tree.complete and not tree.bounded, (
            f"{path.name}: neither finite nor shown unbounded"
        )
        return
    timed = doc.model_copy(
        update={
            "interpretation": Interpretation(),
            "timing": Timing(
                transitions={t: TransitionTiming(rate_per_s=1.0) for t in doc.net.transition_ids}
            ),
        }
    )
    graph = gspn_explore(build_model(timed), max_states=LIMIT)
    assert len(graph.markings) == ss.n_states
    assert len(graph.src) == ss.n_edges

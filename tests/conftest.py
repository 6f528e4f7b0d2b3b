"""What the tests share: the repository's and the reference nets' paths, free
ports, a net builder and the reference-net loaders.

Tests import these helpers (``from tests.conftest import REFERENCE,
free_port``); the reference nets written by others stay in
``../shared/reference`` and a missing one fails its test with the path,
never skips it.
"""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from backend.petri.net import Arc, ArcKind, PetriNet, Place, Transition

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "nets" / "examples"
REFERENCE = (ROOT.parent / "shared" / "reference").resolve()


def reference(*parts: str) -> Path:
    """A file or folder of ../shared/reference; fails (never skips) when missing."""
    path = REFERENCE.joinpath(*parts)
    if not path.exists():
        pytest.fail(
            f"reference net missing: {path} (the folder ../shared/reference next to the repository)"
        )
    return path


def mcc_net(name: str) -> PetriNet:
    """A net of the Model Checking Contest folder, read with rtm's PNML loader."""
    from backend.petri.io import load_net_file

    return load_net_file(reference("mcc", f"{name}.pnml")).net


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port nobody listens on right now (the kernel's choice)."""
    with socket.socket() as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def make_net(
    m0: dict[str, int],
    transitions: dict[str, tuple[dict[str, int], dict[str, int]]],
    capacity: dict[str, int] | None = None,
    inhibitors: dict[str, dict[str, int]] | None = None,
) -> PetriNet:
    """A net from ``{t: (inputs, outputs)}`` with arc weights; places in the
    order of ``m0`` (their initial marking), optional capacities and
    inhibitor arcs ``{t: {place: weight}}``."""
    capacity = capacity or {}
    arcs = []
    for t, (ins, outs) in transitions.items():
        arcs += [Arc(source=p, target=t, weight=w) for p, w in ins.items()]
        arcs += [Arc(source=t, target=p, weight=w) for p, w in outs.items()]
    for t, inh in (inhibitors or {}).items():
        arcs += [Arc(source=p, target=t, weight=w, kind=ArcKind.INHIBITOR) for p, w in inh.items()]
    return PetriNet(
        places=[Place(id=p, initial_tokens=n, capacity=capacity.get(p)) for p, n in m0.items()],
        transitions=[Transition(id=t) for t in transitions],
        arcs=arcs,
    )

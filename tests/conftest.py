"""What the tests share: the repository's and the reference nets' paths, free
ports, process checks, a net builder and the reference-net loaders.

Tests import these helpers (``from tests.conftest import REFERENCE,
free_port``); the reference nets written by others stay in
``../shared/reference`` and a missing one fails its test with the path,
never skips it. Subprocesses (``rtm serve``, ``rtm task-server``, the Puma
driver) are started with :mod:`backend.launch`, which bench/ and examples/
use too.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from backend.launch import free_port, socket_path, wait_until  # noqa: F401 (for the tests)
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


def pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie (dead for our purpose)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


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

"""The reachability search of a net file, started before the document layer loads.

A one-shot ``rtm analyze FILE`` spends its first quarter second importing
pydantic, building the document models and validating the file, and only
then starts the search, which runs in C without the GIL. Both are needed;
neither needs the other's result until the report is assembled. So the
command reads the JSON file first, with nothing but numpy, compiles the arcs
it finds (:class:`~backend.petri.compiled.CompiledNet` reads any object of
the net's shape) and starts the search on a thread of its own; the process
meanwhile loads the document layer and validates the file as always.

The early search is a guess about what the validated document will say, so
its result is used only when it is known to be the right one:
:meth:`EarlySearch.result_for` compares the compiled form of the validated
net, array by array, and the state limit, with those the search ran on, and
returns None (the report then searches as without it) on any difference.
The file is read by the same bounded JSON reader the document layer uses.
Anything the early reader does not know for sure (a document that is not a
plain JSON net, a field of the wrong type) means no early search: the
document layer, not this module, reports what is wrong with a file.

It runs only where a second core is free (:func:`~backend.analysis.parallel.threads_allowed`):
on one core the two would share it and gain nothing.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from backend.analysis.parallel import threads_allowed
from backend.analysis.reachability import StateSpace, finish_search, prepare_search
from backend.analysis.statespace_limit import MAX_STATES
from backend.petri.compiled import CompiledNet
from backend.petri.errors import NetError
from backend.petri.limits import MAX_TOKENS, loads_json

ProgressFn = Callable[[int, int], None]

# Largest file read early. Reading, checking and compiling a file here costs
# the calling thread about 55 ms per MiB before anything else can start
# (measured: 36 ms for a ring of 1,000 places in 0.5 MiB, 256 ms for 10,000
# in 4.7 MiB), and the imports it overlaps take about 0.2 s: past a MiB the
# head start is worth less than it costs. The report's own search of a large
# net already runs beside its invariants.
EARLY_BYTES = 1 << 20


class _CalledOff(Exception):
    """The early search's result will not be used: it stops where it next hands back."""


@dataclass(frozen=True)
class _Place:
    id: str
    initial_tokens: int
    capacity: int | None


@dataclass(frozen=True)
class _Arc:
    source: str
    target: str
    weight: int
    kind: str


@dataclass(frozen=True)
class _Net:
    """The arcs and places of a net file as plain values (the attributes
    :meth:`CompiledNet.from_net` reads)."""

    places: tuple[_Place, ...]
    transition_ids: tuple[str, ...]
    arcs: tuple[_Arc, ...]

    @property
    def place_ids(self) -> tuple[str, ...]:
        return tuple(p.id for p in self.places)


def _count(value: object, default: int | None, least: int) -> int | None:
    """A JSON integer field as the document layer reads it, or raise
    ValueError for anything it might read otherwise or refuse (bools,
    floats, numbers out of its bounds)."""
    if value is None:
        return default
    if type(value) is not int or not least <= value <= MAX_TOKENS:
        raise ValueError(value)
    return value


def _name(value: object) -> str:
    """An element id as the document layer reads it (a JSON string), or raise ValueError."""
    if type(value) is not str:
        raise ValueError(value)
    return value


def _plain_net(data: object) -> _Net | None:
    """The net of a parsed JSON document, or None when it is not plainly one."""
    if not isinstance(data, dict) or data.get("format", "rtm-net") != "rtm-net":
        return None
    net = data.get("net")
    if not isinstance(net, dict):
        return None
    try:
        places = tuple(
            _Place(
                _name(p["id"]),
                _count(p.get("initial_tokens"), 0, 0),
                _count(p.get("capacity"), None, 1),
            )
            for p in net.get("places", ())
        )
        transitions = tuple(_name(t["id"]) for t in net.get("transitions", ()))
        arcs = tuple(
            _Arc(
                _name(a["source"]),
                _name(a["target"]),
                _count(a.get("weight"), 1, 1),
                a.get("kind", "normal"),
            )
            for a in net.get("arcs", ())
        )
    except (KeyError, TypeError, ValueError):
        return None
    if any(p.capacity is not None and p.initial_tokens > p.capacity for p in places):
        return None
    ids = {p.id for p in places}
    t_ids = set(transitions)
    for a in arcs:
        if a.kind not in ("normal", "inhibitor"):
            return None
        # Exactly one end a place and the other a transition, or the file is
        # left to the document layer's error.
        if not ((a.source in ids and a.target in t_ids) or (a.source in t_ids and a.target in ids)):
            return None
    if len(ids) != len(places) or len(t_ids) != len(transitions):
        return None
    return _Net(places, transitions, arcs)


def _same_net(a: CompiledNet, b: CompiledNet) -> bool:
    """The two compiled nets are the same net, array for array."""
    if a.place_ids != b.place_ids or a.transition_ids != b.transition_ids:
        return False
    pairs = [(a.capacity, b.capacity), (a.m0, b.m0)]
    for rel in ("pre_csr", "post_csr", "inhibit_csr"):
        x, y = getattr(a, rel), getattr(b, rel)
        pairs += [(x.ptr, y.ptr), (x.index, y.index), (x.value, y.value)]
    return all(np.array_equal(u, v) for u, v in pairs)


class EarlySearch:
    """A reachability search running on its own thread while the process loads.

    The Python part of the search's set-up (:func:`prepare_search`) runs in
    the calling thread, before the thread starts: on the thread it would
    trade the GIL with the imports every switch interval. The thread then
    spends its time in C, the GIL released; the state space is made in the
    caller's thread once the result is asked for. A tiny state space is
    searched outright, with no thread at all.
    """

    def __init__(self, net: CompiledNet, max_states: int) -> None:
        self.net = net
        self.max_states = max_states
        self.progress: ProgressFn | None = None  # set once the caller can show progress
        self._called_off = threading.Event()
        self._complete = False
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None
        prepared = prepare_search(net, max_states)
        self._search = prepared
        if isinstance(prepared, StateSpace):
            return

        def tell(n: int, level: int) -> None:
            if self._called_off.is_set():
                raise _CalledOff
            if self.progress is not None:
                self.progress(n, level)

        def run() -> None:
            try:
                self._complete = prepared.run(tell)
            except BaseException as err:  # handed to the caller by result_for
                self._error = err

        self._thread = threading.Thread(target=run, name="rtm-early-search", daemon=True)
        self._thread.start()

    def result_for(self, net: CompiledNet, max_states: int) -> StateSpace | None:
        """The :class:`~backend.analysis.reachability.StateSpace` of ``net`` when
        this search ran on the same net with the same limit, else None (and
        the search is called off). Waits for the search; raises its error."""
        if max_states != self.max_states or not _same_net(net, self.net):
            self.call_off()
            return None
        if isinstance(self._search, StateSpace):
            return self._search
        assert self._thread is not None
        self._thread.join()
        if self._error is not None:
            raise self._error
        self._search = finish_search(self._search, self._complete, self.progress)
        return self._search

    def call_off(self) -> None:
        """Stop the search where it next hands back (its result is never read)."""
        self._called_off.set()


def start(path: str, max_states: int = MAX_STATES) -> EarlySearch | None:
    """The search of the JSON net file at ``path`` started on a thread, or None
    (no second core free, or a file the early reader leaves to the document layer)."""
    if not threads_allowed():
        return None
    try:
        file = Path(path)
        if file.stat().st_size > EARLY_BYTES:
            return None
        raw = file.read_bytes()
        if raw.lstrip()[:1] != b"{":
            return None  # PNML, or a UTF-16 file: the document layer reads those
        net = _plain_net(loads_json(raw))
    except (OSError, NetError, ValueError, RecursionError):
        return None
    if net is None:
        return None
    return EarlySearch(CompiledNet.from_net(net), max_states)


def from_argv(argv: Sequence[str]) -> EarlySearch | None:
    """:func:`start` for the arguments of ``rtm analyze`` when they are plainly
    ``FILE [--json] [--max-states N]`` (any order), else None: the command's
    own parser reads every other form, and a guess it disagrees with is
    dropped by :meth:`EarlySearch.result_for`."""
    files: list[str] = []
    max_states = MAX_STATES
    args = list(argv)
    while args:
        arg = args.pop(0)
        if arg == "--json":
            continue
        if arg == "--max-states" or arg.startswith("--max-states="):
            value = arg.partition("=")[2] if "=" in arg else (args.pop(0) if args else "")
            # At most ten ASCII digits: str.isdigit admits "²", which int()
            # refuses, and int() refuses more than 4,300 digits
            plain = value.isascii() and value.isdigit() and len(value) <= 10
            if not (plain and 1 <= int(value) < 2**31):
                return None
            max_states = int(value)
        elif arg.startswith("-"):
            return None
        else:
            files.append(arg)
    if len(files) != 1:
        return None
    return start(files[0], max_states)

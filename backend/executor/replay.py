"""Rebuild markings from a run's records alone.

The state equation of the net, m' = m + C[:, t] (Murata 1989, eq. (6)),
applied to every ``fired`` record, plus the operator's ``token_changed``
deltas, starting from the ``run_started`` marking, reproduces the marking
after every record; nothing else in the log changes the marking.
"""

from __future__ import annotations

from collections.abc import Iterable

from pydantic import BaseModel

from backend.petri.compiled import CompiledNet
from backend.petri.document import NetDocument
from backend.petri.errors import NetError
from backend.petri.marking import Marking


def replay_markings(doc: NetDocument, records: Iterable[BaseModel]) -> list[tuple[int, Marking]]:
    """(seq, marking after that record) for every record of one run.

    Raises:
        NetError: the log does not start with ``run_started``, names an
            unknown transition or place, or drives a place negative.
    """
    cn = CompiledNet.from_net(doc.net)
    tindex, pindex = cn.transition_index, cn.place_index
    delta = cn.arc_pairs.delta
    m: list[int] | None = None
    out: list[tuple[int, Marking]] = []
    for rec in records:
        kind = getattr(rec, "type", None)
        seq = getattr(rec, "seq", -1)
        if kind == "run_started":
            m = [0] * cn.n_places
            for p, n in rec.marking.items():  # type: ignore[attr-defined]
                if p not in pindex:
                    raise NetError(f"record {seq}", f"unknown place {p!r}")
                m[pindex[p]] = n
        elif m is None:
            raise NetError(f"record {seq}", "the log does not start with run_started")
        elif kind == "fired":
            t = rec.transition  # type: ignore[attr-defined]
            if t not in tindex:
                raise NetError(f"record {seq}", f"unknown transition {t!r}")
            for i, d in delta[tindex[t]]:
                m[i] += d
        elif kind == "token_changed":
            p = rec.place  # type: ignore[attr-defined]
            if p not in pindex:
                raise NetError(f"record {seq}", f"unknown place {p!r}")
            m[pindex[p]] += rec.delta  # type: ignore[attr-defined]
        if min(m) < 0:
            raise NetError(f"record {seq}", "the marking would become negative")
        out.append((seq, _marking(cn, m)))
    return out


def _marking(cn: CompiledNet, m: list[int]) -> Marking:
    return Marking({p: n for p, n in zip(cn.place_ids, m, strict=True) if n})


def replay_marking(doc: NetDocument, records: Iterable[BaseModel], upto_seq: int) -> Marking:
    """The marking right after record ``upto_seq``."""
    last: Marking | None = None
    for seq, marking in replay_markings(doc, records):
        if seq > upto_seq:
            break
        last = marking
    if last is None:
        raise NetError(f"record {upto_seq}", "no such step in the log")
    return last

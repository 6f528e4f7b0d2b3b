"""Immutable markings x: P -> {0, 1, 2, ...} (paper II.A), with omega for
coverability (Karp and Miller 1969)."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Final


class _Omega:
    """The symbol omega: 'arbitrarily many tokens'. A singleton that compares
    greater than every integer and absorbs addition and subtraction."""

    _instance: _Omega | None = None

    def __new__(cls) -> _Omega:
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "OMEGA"

    def __str__(self) -> str:
        return "omega"

    def __reduce__(self) -> str:
        return "OMEGA"


OMEGA: Final = _Omega()

TokenCount = int | _Omega


class Marking(Mapping[str, TokenCount]):
    """An immutable marking keyed by place id. Places not listed hold 0 tokens.

    Equality and hashing take every token count into account and ignore
    zero entries, so ``Marking({"p": 0}) == Marking({})``.

    >>> m = Marking({"p1": 1, "p2": 0})
    >>> m["p1"], m["p2"], m["p3"]
    (1, 0, 0)
    >>> m == Marking({"p1": 1})
    True
    """

    __slots__ = ("_hash", "_tokens")

    def __init__(self, tokens: Mapping[str, TokenCount] | None = None) -> None:
        clean: dict[str, TokenCount] = {}
        for place, n in (tokens or {}).items():
            if n is OMEGA:
                clean[place] = OMEGA
            elif isinstance(n, bool) or not isinstance(n, int):
                raise TypeError(f"place {place!r}: token count must be an int, got {n!r}")
            elif n < 0:
                raise ValueError(f"place {place!r}: negative token count {n}")
            elif n:
                clean[place] = n
        self._tokens = clean
        self._hash = hash(frozenset(clean.items()))

    def __getitem__(self, place: str) -> TokenCount:
        return self._tokens.get(place, 0)

    def __iter__(self) -> Iterator[str]:
        return iter(self._tokens)

    def __len__(self) -> int:
        return len(self._tokens)

    def __contains__(self, place: object) -> bool:
        return place in self._tokens

    def __hash__(self) -> int:
        return self._hash

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Marking):
            return self._tokens == other._tokens
        return NotImplemented

    def __repr__(self) -> str:
        inner = ", ".join(f"{p}: {n!r}" for p, n in sorted(self._tokens.items()))
        return f"Marking({{{inner}}})"

    def as_dict(self) -> dict[str, TokenCount]:
        return dict(self._tokens)

    def covers(self, other: Marking) -> bool:
        """True when self >= other place by place (omega covers everything)."""
        for place, n in other._tokens.items():
            mine = self[place]
            if mine is OMEGA:
                continue
            if n is OMEGA or mine < n:
                return False
        return True

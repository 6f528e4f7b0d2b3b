"""The JSON nesting bound against the depth of the parsed value: brackets,
quotes and backslashes inside strings must never count."""

from __future__ import annotations

import json

from hypothesis import given, settings
from hypothesis import strategies as st

from backend.petri.limits import MAX_DEPTH, json_too_deep

# strings full of what could fool a scanner: brackets, quotes, backslashes
TRICKY = st.text(alphabet='[]{}"\\ab', max_size=6)


def depth(value: object) -> int:
    if isinstance(value, list):
        return 1 + max((depth(v) for v in value), default=0)
    if isinstance(value, dict):
        return 1 + max((depth(v) for v in value.values()), default=0)
    return 0


@st.composite
def nested(draw: st.DrawFn) -> object:
    value: object = draw(st.one_of(TRICKY, st.integers(), st.none()))
    for _ in range(draw(st.integers(MAX_DEPTH - 4, MAX_DEPTH + 4))):
        if draw(st.booleans()):
            value = [draw(TRICKY), value] if draw(st.booleans()) else [value]
        else:
            value = {draw(TRICKY): value, "k": draw(TRICKY)}
    return value


@settings(max_examples=200, deadline=None)
@given(nested(), st.booleans())
def test_depth_bound_matches_the_parsed_value(value: object, indent: bool) -> None:
    raw = json.dumps(value, indent=1 if indent else None).encode()
    assert json_too_deep(raw) == (depth(value) > MAX_DEPTH)


def test_escaped_backslash_before_a_closing_quote() -> None:
    # "\\" ends the string: the brackets after it are structure again
    inner = b'["\\\\", ' * (MAX_DEPTH + 1) + b"1" + b"]" * (MAX_DEPTH + 1)
    assert json_too_deep(inner)
    assert depth(json.loads(inner)) == MAX_DEPTH + 1
    # "\"[" keeps the bracket inside the string
    quoted = b'["\\"[' + b"[" * MAX_DEPTH + b'"]'
    assert not json_too_deep(quoted)

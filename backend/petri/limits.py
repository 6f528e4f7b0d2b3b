"""Bounds on every input format, checked before its parser runs.

Parsers of nested formats recurse (CPython's ``json`` raises RecursionError
past ~1,000 levels, a recursive-descent condition parser sooner), ``int()``
refuses more than 4,300 digits with a ValueError (CVE-2020-10735), and a
string with a lone surrogate cannot be encoded for the store. Each format
is bounded here, once, and bad input becomes a :class:`NetError` naming the
element, the limit and what was found (exit 2 in the CLI, 4xx in the API):

* JSON (net documents, request bodies, options files): size, nesting depth,
  integer digits, strings of Unicode scalar values (:func:`loads_json`).
* Conditions: length, nesting of parentheses and ``not``, number of events
  (:func:`check_condition_text`, used by the parser itself).
* PNML (XML): size (:func:`check_size`), element depth (:data:`MAX_DEPTH`,
  in the XML parser's start handler), integer digits (:func:`bounded_int`).

The figures are far above any net rtm is meant for (the paper's nets have
tens of elements; the reference nets below 10,000) and far below what
exhausts a parser.
"""

from __future__ import annotations

import json
import re
from typing import Any

from backend.petri.errors import NetError

MAX_DEPTH = 64  # JSON arrays/objects, XML elements
MAX_INT_DIGITS = 18  # a count in a file: an int64 (CompiledNet's arrays) has 19
# any integer in JSON: far below int()'s 4,300 and its quadratic cost, above
# any parameter a task server takes (the models bound the values themselves)
MAX_JSON_INT_DIGITS = 1000
MAX_DOCUMENT_BYTES = 64 * 1024 * 1024  # a net file or a body
# Token counts and weights stay far below 2**63 so that the int64 vectors of
# the compiled form cannot overflow when weights are added along a search.
MAX_TOKENS = 10**12
MAX_CONDITION_CHARS = 10_000
MAX_CONDITION_DEPTH = 64  # nested "(" and "not"
MAX_CONDITION_EVENTS = 256  # the conflict check expands over the events

# a UTF-16 surrogate that is not part of a pair, as Python holds it after
# decoding JSON's "\ud800"
_SURROGATE = re.compile("[\ud800-\udfff]")
# a surrogate escape (paired or not), or one encoded by "surrogatepass"
_MAYBE_SURROGATE = re.compile(rb"\\u[dD][89a-fA-F][0-9a-fA-F]{2}|\xed[\xa0-\xbf]")
# TOML strings (basic, literal, multi-line) and comments: no code inside
_TOML_NON_CODE = re.compile(
    r'"""[\s\S]*?"""|\'\'\'[\s\S]*?\'\'\'|"(?:[^"\\\n]|\\.)*"|\'[^\'\n]*\'|#[^\n]*'
)
# a decimal integer that is not part of a float, a date or a name
_TOML_INT = re.compile(r"(?<![\w.:-])[+-]?[0-9][0-9_]*(?![\w.:-])")
_NOT_STRUCTURE = bytes(b for b in range(256) if b not in b'"[]{}')


def check_size(data: bytes | str, element: str, limit: int = MAX_DOCUMENT_BYTES) -> None:
    """Refuse a document of more than ``limit`` bytes (characters for text)."""
    if len(data) > limit:
        raise NetError(element, f"is {len(data)} bytes long, at most {limit} are accepted")


def json_too_deep(raw: bytes, limit: int = MAX_DEPTH) -> bool:
    """Whether JSON text nests arrays and objects more than ``limit`` deep,
    brackets inside strings not counted; linear time, no recursion.

    >>> json_too_deep(b"[" * 65 + b"]" * 65)
    True
    >>> json_too_deep(b'{"a": [1, {"b": "' + b"[" * 100 + b'"}]}')
    False
    """
    if raw.count(b"[") + raw.count(b"{") <= limit:
        return False
    import numpy as np

    # Inside a string, an escaped backslash or quote cannot end it; dropping
    # them (left to right, as a JSON reader reads escapes) leaves quotes that
    # open and close strings alternately. Whole-buffer operations: a regex
    # pass over every string took seconds and ~7x the document in pieces.
    text = raw.replace(b"\\\\", b"").replace(b'\\"', b"").translate(None, _NOT_STRUCTURE)
    codes = np.frombuffer(text, dtype=np.uint8)
    outside = (np.cumsum(codes == ord('"'), dtype=np.int32) & 1) == 0
    steps = ((codes == ord("[")) | (codes == ord("{"))).astype(np.int8)
    steps -= (codes == ord("]")) | (codes == ord("}"))
    steps *= outside
    return bool(steps.size) and int(np.cumsum(steps, dtype=np.int32).max()) > limit


def check_toml_text(text: str, element: str) -> None:
    """Bound TOML before :mod:`tomllib` reads it: size, nesting of arrays
    and inline tables (tomllib recurses), integer digits (it calls int()).

    >>> check_toml_text("a = [[1, 2], {b = 3}]  # [[[", "f")
    >>> check_toml_text("a = " + "9" * 30, "f")
    Traceback (most recent call last):
    ...
    backend.petri.errors.NetError: f: an integer of 30 digits; at most 18 are accepted
    """
    check_size(text, element)
    bare = _TOML_NON_CODE.sub(" ", text)
    # table headers ([name], [[name]]) close on their line and add nothing
    if json_too_deep(bare.encode("utf-8", "surrogatepass")):
        raise NetError(element, f"arrays or inline tables nested more than {MAX_DEPTH} deep")
    for number in _TOML_INT.finditer(bare):
        digits = len(number.group().replace("_", "").lstrip("+-"))
        if digits > MAX_INT_DIGITS:
            raise NetError(
                element, f"an integer of {digits} digits; at most {MAX_INT_DIGITS} are accepted"
            )


def _bounded_int(text: str) -> int:
    digits = len(text.lstrip("-"))
    if digits > MAX_JSON_INT_DIGITS:
        raise _TooManyDigits(digits)
    return int(text)


class JsonSyntaxError(NetError):
    """Text that is not JSON at all (as opposed to JSON beyond the bounds)."""


class _TooManyDigits(ValueError):
    def __init__(self, digits: int) -> None:
        super().__init__(digits)
        self.digits = digits


def loads_json(data: bytes | str, element: str = "document") -> Any:
    """Parse JSON text within the bounds of this module.

    Raises:
        NetError: naming ``element`` (or the path inside it) on invalid JSON,
            a document over :data:`MAX_DOCUMENT_BYTES`, nesting deeper than
            :data:`MAX_DEPTH`, an integer of more than
            :data:`MAX_JSON_INT_DIGITS` digits or a lone surrogate in a string.
    """
    check_size(data, element)
    raw = data.encode("utf-8", "surrogatepass") if isinstance(data, str) else data
    if json_too_deep(raw):
        raise NetError(element, f"nested more than {MAX_DEPTH} levels deep")
    try:
        value = json.loads(data, parse_int=_bounded_int)
    except _TooManyDigits as err:
        raise NetError(
            element,
            f"an integer of {err.digits} digits; at most {MAX_JSON_INT_DIGITS} are accepted",
        ) from None
    except json.JSONDecodeError as err:
        raise JsonSyntaxError(
            element, f"invalid JSON at line {err.lineno} column {err.colno}: {err.msg}"
        ) from None
    except (UnicodeDecodeError, ValueError) as err:
        raise JsonSyntaxError(element, f"invalid JSON: {err}") from None
    if _MAYBE_SURROGATE.search(raw):  # the walk only when a surrogate may be there
        check_text_tree(value, element)
    return value


def check_text_tree(value: Any, element: str) -> None:
    """Refuse a lone surrogate in any string (key or value) of a parsed JSON
    value, naming its path; iterative, so any depth is fine."""
    stack: list[tuple[Any, str]] = [(value, element)]
    while stack:
        item, path = stack.pop()
        if isinstance(item, str):
            check_scalar_values(item, path)
        elif isinstance(item, dict):
            for key, child in item.items():
                check_scalar_values(key, f"{path}: key")
                stack.append((child, f"{path}.{key}"))
        elif isinstance(item, list):
            stack.extend((child, f"{path}[{i}]") for i, child in enumerate(item))


def check_scalar_values(text: str, element: str) -> None:
    """Refuse a string that is not a sequence of Unicode scalar values (a
    lone surrogate: no UTF-8 encoding exists for it)."""
    found = _SURROGATE.search(text)
    if found is not None:
        raise NetError(
            element,
            f"a lone surrogate U+{ord(found.group()):04X} at position {found.start()} "
            "is not a Unicode character",
        )


def bounded_int(text: str, element: str) -> int:
    """``int(text)`` of a decimal numeral of at most :data:`MAX_INT_DIGITS`
    digits (sign and leading ``+`` allowed)."""
    digits = len(text.strip().lstrip("+-"))
    if digits > MAX_INT_DIGITS:
        raise NetError(
            element, f"a number of {digits} digits; at most {MAX_INT_DIGITS} are accepted"
        )
    return int(text)

"""Reading a TOML file into a pydantic model, errors naming the element.

rtm reads three kinds of TOML file: the location file (which task server
hosts an action, :mod:`backend.executor.locations`), the local-process file
of ``rtm serve`` (:mod:`backend.services.processes`) and the task server's
description file (:mod:`backend.taskserver.config`). Each is one pydantic
model; this module is the one place that reads the file, parses the TOML and
turns the first validation error into ``<file>: <dotted.element>: <problem>``
(the message a CLI prints with exit code 2), so the three read alike.
"""

from __future__ import annotations

import tomllib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import ClassVar, TypeVar

from pydantic import BaseModel, ValidationError
from pydantic_core import ErrorDetails

from backend.petri.errors import NetError
from backend.petri.frozen import FrozenModel
from backend.petri.limits import check_toml_text

M = TypeVar("M", bound=BaseModel)
ErrorFactory = Callable[[str, str], Exception]


class TomlModel(FrozenModel):
    """Base of a file's models: unknown keys are refused, values frozen.

    ``sections`` (a class attribute) names the top-level tables for the
    message about an unknown section.
    """

    sections: ClassVar[str] = ""


def read_toml(
    path: str | Path, what: str = "file", error: ErrorFactory = NetError
) -> dict[str, object]:
    """The parsed TOML of ``path``; ``error(element, problem)`` when unreadable.

    Args:
        path: the file.
        what: what the file is, for the message ("the local process file").
        error: the exception to raise, called with the element and the problem.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
        check_toml_text(text, str(p))
        return tomllib.loads(text)
    except NetError as err:
        raise error(str(p), err.problem) from None
    except OSError as err:
        raise error(str(p), f"cannot read {what}: {err.strerror}") from None
    except UnicodeDecodeError as err:
        raise error(str(p), f"cannot read {what}: not UTF-8 text ({err.reason})") from None
    except tomllib.TOMLDecodeError as err:
        raise error(str(p), f"invalid TOML: {err}") from None


def element_path(data: object, loc: tuple[int | str, ...]) -> str:
    """The dotted name of the element at pydantic's ``loc`` in ``data``.

    An entry of an array of tables is named by its ``name`` key when it has
    one (``action[grasp].timeout_s``), else by its index.

    >>> element_path({"process": [{"name": "arm"}]}, ("process", 0, "argv"))
    'process[arm].argv'
    >>> element_path({"servers": {}}, ("servers", "a", "url"))
    'servers.a.url'
    """
    parts: list[str] = []
    node: object = data
    for key in loc:
        if isinstance(key, int) and isinstance(node, list) and parts:
            node = node[key] if key < len(node) else None
            name = node.get("name") if isinstance(node, dict) else None
            parts[-1] = f"{parts[-1]}[{name or key}]"
            continue
        parts.append(str(key))
        node = node.get(key) if isinstance(node, dict) else None
    return ".".join(parts)


def _problem(first: ErrorDetails, sections: str) -> str:
    kind = first["type"]
    if kind == "extra_forbidden":
        if len(first["loc"]) == 1:
            return f"unknown section (expected {sections})" if sections else "unknown section"
        return "unknown key"
    if kind == "missing":
        return f"{first['loc'][-1]} is required"
    return str(first["msg"]).removeprefix("Value error, ")


def validate_toml(
    model: type[M],
    data: object,
    source: str,
    error: ErrorFactory = NetError,
    context: Mapping[str, object] | None = None,
) -> M:
    """``data`` validated as ``model``; the first error as ``error``.

    Args:
        model: the file's model (a :class:`TomlModel`).
        data: the parsed TOML.
        source: the file's name, the first part of every element.
        error: the exception to raise, called with the element and the problem.
        context: pydantic validation context for the model's validators.

    Raises:
        whatever ``error`` makes, with element ``<source>: <dotted.path>``.
    """
    try:
        return model.model_validate(data, context=context)
    except ValidationError as err:
        first = err.errors()[0]
        where = element_path(data, tuple(first["loc"])) or "file"
        raise error(f"{source}: {where}", _problem(first, getattr(model, "sections", ""))) from None

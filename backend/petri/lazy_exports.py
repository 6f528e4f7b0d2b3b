"""Re-exports of a package's public names, imported on first use (PEP 562).

A package's ``__init__`` that imported every module to re-export its names
would make importing any one module of the package load all the others'
dependencies (pydantic and the document models, scipy, numba). With
:func:`lazy_exports` the package lists where each name lives, and a name's
module is imported only when the name is first read.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable
from typing import Any


def lazy_exports(
    package: str, exports: dict[str, tuple[str, ...]]
) -> tuple[list[str], Callable[[str], Any], Callable[[], list[str]]]:
    """``(__all__, __getattr__, __dir__)`` for ``package``, whose module
    ``package.M`` defines the names ``exports[M]``. A name read once is
    kept in the package's namespace, so later reads are plain lookups."""
    where = {name: module for module, names in exports.items() for name in names}
    names = sorted(where)

    def getattr_(name: str) -> Any:
        module = where.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{module}"), name)
        setattr(sys.modules[package], name, value)
        return value

    def dir_() -> list[str]:
        return names

    return names, getattr_, dir_

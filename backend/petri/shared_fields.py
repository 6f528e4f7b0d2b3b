"""One fields-set object per distinct set of given keys, for the many small
frozen models of a net.

pydantic keeps, on every model instance, the set of field names the input
gave (``model_fields_set``). Each is its own ``set``: with five names it
takes ~730 bytes, more than the element's values, so a document of 100,000
places and 200,000 arcs held ~230 MB of copies of three distinct sets.
Frozen models never add to that set (assignment raises first) and pydantic
copies it in ``model_copy``, so instances whose sets are equal can share
one object; what ``model_fields_set`` returns is unchanged. The sharing is
done as each element is validated (an after-validator), so the copies are
freed at once and never pile up.
"""

from __future__ import annotations

from typing import TypeVar

from pydantic import BaseModel

M = TypeVar("M", bound=BaseModel)

_set_attr = object.__setattr__
# model class -> the fields set its last instance shares (sets are never changed)
_LAST: dict[type, set[str]] = {}


def share_fields_set(model: M) -> M:
    """``model`` with its fields set replaced by an equal one already shared
    by an earlier instance of its class (for frozen models only)."""
    s = model.__pydantic_fields_set__
    last = _LAST.get(type(model))
    if last is not None and last is not s and last == s:
        _set_attr(model, "__pydantic_fields_set__", last)
    else:
        _LAST[type(model)] = s
    return model

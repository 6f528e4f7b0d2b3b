"""ROS 2 interface types: CDR bytes and RIHS01 type hashes, without a ROS install.

Message types come from one of rosbags' standard stores (``kilted``,
``jazzy``, ...) and from ``.msg``, ``.srv`` and ``.action`` files named by
the user (``<package>/<msg|srv|action>/<Name>.<ext>``); nothing is fetched
at run time. A service ``pkg/srv/Foo`` adds ``Foo_Request``,
``Foo_Response`` and ``Foo_Event`` as rosidl generates them; an action
``pkg/action/Bar`` adds ``Bar_Goal``, ``Bar_Result``, ``Bar_Feedback``, the
services ``Bar_SendGoal`` and ``Bar_GetResult`` and the message
``Bar_FeedbackMessage`` (rosidl's action-to-IDL rules, ``action_msgs``
design article). ``action_msgs/srv/CancelGoal`` is built in.

CDR is the XCDR1 little-endian encoding with its 4-byte header
``00 01 00 00`` (rosbags' serializer, the one rmw_zenoh and DDS put on the
wire).

The type hash is REP-2011's RIHS01: SHA-256 of the JSON of the type's
``TypeDescription`` (the type and every type it refers to, sorted by name,
fields only), as ``rosidl_generator_type_description`` writes it. rosidl
maps the ``.msg`` type ``char`` to ``uint8`` before hashing, so it is
hashed as ``uint8`` here (rosbags' own hash keeps ``char``).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal, TypedDict, get_args

from pydantic import JsonValue

from backend.ros2.names import split_type

if TYPE_CHECKING:  # rosbags is imported where it is used (it is slow to import)
    from rosbags.interfaces.typing import Constdefs, Fielddefs, FieldDesc, Typesdict

Store = Literal["humble", "iron", "jazzy", "kilted", "lyrical", "latest"]
"""A rosbags type store: the interface definitions of one ROS 2 distribution."""
STORES: tuple[Store, ...] = get_args(Store)
DEFAULT_STORE: Store = "kilted"

# rosidl TypeDescription FieldType ids (type_description_interfaces/msg/FieldType)
_TYPE_ID = {
    "int8": 2,
    "uint8": 3,
    "int16": 4,
    "uint16": 5,
    "int32": 6,
    "uint32": 7,
    "int64": 8,
    "uint64": 9,
    "float32": 10,
    "float64": 11,
    "float128": 12,
    "char": 3,  # rosidl: msg char -> IDL uint8
    "bool": 15,
    "byte": 16,
    "string": 17,
    "bounded_string": 21,
}
_NESTED = 1
_ARRAY, _BOUNDED_SEQUENCE, _SEQUENCE = 48, 96, 144
_NUMPY = {
    "int8": "int8",
    "uint8": "uint8",
    "int16": "int16",
    "uint16": "uint16",
    "int32": "int32",
    "uint32": "uint32",
    "int64": "int64",
    "uint64": "uint64",
    "float32": "float32",
    "float64": "float64",
    "char": "uint8",
    "byte": "uint8",
    "bool": "bool",
}


MessageData = dict[str, JsonValue]
"""A message as plain data: its fields by name, each a number, a string, a
bool, a list or a nested message (what :meth:`Interfaces.encode` takes and
:meth:`Interfaces.decode` gives)."""

Definition = tuple["Constdefs", "Fielddefs"]
"""A rosbags type definition: (constants, fields)."""


class _FieldType(TypedDict):
    """``type_description_interfaces/msg/FieldType``."""

    type_id: int
    capacity: int
    string_capacity: int
    nested_type_name: str


class _Field(TypedDict):
    """``type_description_interfaces/msg/Field`` (default value left out, as rosidl hashes it)."""

    name: str
    type: _FieldType


class _TypeDescription(TypedDict):
    """``type_description_interfaces/msg/IndividualTypeDescription``."""

    type_name: str
    fields: list[_Field]


class InterfaceError(ValueError):
    """An unknown type, a bad definition file or a value that does not fit its type."""


@dataclass(frozen=True)
class ServiceTypes:
    """A service type and its request and response messages."""

    name: str
    request: str
    response: str


@dataclass(frozen=True)
class ActionTypes:
    """An action type and the types of its three services and two topics."""

    name: str
    goal: str
    result: str
    feedback: str
    send_goal: ServiceTypes
    get_result: ServiceTypes
    feedback_message: str
    cancel_goal: ServiceTypes
    status: str = "action_msgs/msg/GoalStatusArray"


def _nested(name: str) -> FieldDesc:
    from rosbags.interfaces import Nodetype

    return (Nodetype.NAME, name)


def _base(name: str) -> FieldDesc:
    from rosbags.interfaces import Nodetype

    return (Nodetype.BASE, (name, 0))


def _sequence_of(name: str, bound: int) -> FieldDesc:
    from rosbags.interfaces import Nodetype

    return (Nodetype.SEQUENCE, ((Nodetype.NAME, name), bound))


def _service_defs(name: str, request: Definition, response: Definition) -> Typesdict:
    """A service's four types as rosidl generates them (Request, Response, Event, the service)."""
    return {
        f"{name}_Request": request,
        f"{name}_Response": response,
        f"{name}_Event": (
            [],
            [
                ("info", _nested("service_msgs/msg/ServiceEventInfo")),
                ("request", _sequence_of(f"{name}_Request", 1)),
                ("response", _sequence_of(f"{name}_Response", 1)),
            ],
        ),
        name: (
            [],
            [
                ("request_message", _nested(f"{name}_Request")),
                ("response_message", _nested(f"{name}_Response")),
                ("event_message", _nested(f"{name}_Event")),
            ],
        ),
    }


def _split_parts(text: str, parts: int, source: str) -> list[str]:
    chunks: list[list[str]] = [[]]
    for line in text.splitlines():
        if line.strip() == "---":
            chunks.append([])
        else:
            chunks[-1].append(line)
    if len(chunks) != parts:
        raise InterfaceError(
            f"{source}: expected {parts} parts separated by '---', found {len(chunks)}"
        )
    return ["\n".join(c) for c in chunks]


class Interfaces:
    """The message, service and action types one run can use."""

    def __init__(self, store: str = DEFAULT_STORE, files: Sequence[str | Path] = ()) -> None:
        from rosbags.typesys import Stores, get_typestore

        if store not in STORES:
            raise InterfaceError(f"store {store!r}: expected one of {', '.join(STORES)}")
        self.store_name = store
        self.ts = get_typestore(
            getattr(Stores, "LATEST" if store == "latest" else f"ROS2_{store.upper()}")
        )
        self.services: dict[str, ServiceTypes] = {}
        self.actions: dict[str, ActionTypes] = {}
        if "action_msgs/msg/GoalInfo" in self.ts.fielddefs:
            self._add_service(
                "action_msgs/srv/CancelGoal",
                ([], [("goal_info", _nested("action_msgs/msg/GoalInfo"))]),
                (
                    [],
                    [
                        ("return_code", _base("int8")),
                        ("goals_canceling", _sequence_of("action_msgs/msg/GoalInfo", 0)),
                    ],
                ),
            )
        for path in files:
            self.load_file(path)

    # ------------------------------------------------------------- loading
    def _parse(self, text: str, type_name: str, source: str) -> Definition:
        from rosbags.typesys import get_types_from_msg
        from rosbags.typesys.base import TypesysError

        try:
            parsed = get_types_from_msg(text, type_name)
        except (TypesysError, Exception) as err:  # the PEG parser raises plain errors too
            raise InterfaceError(f"{source}: cannot parse: {err}") from None
        (definition,) = parsed.values()
        return definition

    def _register(self, defs: Typesdict, source: str) -> None:
        from rosbags.typesys.base import TypesysError

        try:
            self.ts.register(defs)
        except TypesysError as err:
            raise InterfaceError(f"{source}: {err}") from None

    def _add_service(self, name: str, request: Definition, response: Definition) -> ServiceTypes:
        self._register(_service_defs(name, request, response), name)
        types = ServiceTypes(name, f"{name}_Request", f"{name}_Response")
        self.services[name] = types
        return types

    def load_file(self, path: str | Path) -> str:
        """Add the type defined in ``path`` (``<pkg>/<msg|srv|action>/<Name>.<ext>``); return its name."""
        p = Path(path)
        kind = p.suffix.lstrip(".")
        if kind not in ("msg", "srv", "action") or len(p.parts) < 3 or p.parent.name != kind:
            raise InterfaceError(
                f"{p}: a definition file must be <package>/<msg|srv|action>/<Name>.<msg|srv|action>"
            )
        name = f"{p.parent.parent.name}/{kind}/{p.stem}"
        split_type(name)
        try:
            text = p.read_text(encoding="utf-8")
        except OSError as err:
            raise InterfaceError(f"{p}: cannot read file: {err.strerror}") from None
        self.add_definition(name, text, str(p))
        return name

    def add_definition(self, name: str, text: str, source: str | None = None) -> None:
        """Add the type ``name`` (msg, srv or action) from its definition text."""
        src = source or name
        pkg, kind, base = split_type(name)
        if kind == "msg":
            self._register({name: self._parse(text, name, src)}, src)
        elif kind == "srv":
            request, response = _split_parts(text, 2, src)
            self._add_service(
                name,
                self._parse(request, f"{pkg}/srv/{base}_Request", src),
                self._parse(response, f"{pkg}/srv/{base}_Response", src),
            )
        else:
            self._add_action(name, text, src)

    def _add_action(self, name: str, text: str, source: str) -> None:
        goal_text, result_text, feedback_text = _split_parts(text, 3, source)
        goal, result, feedback = (f"{name}_{part}" for part in ("Goal", "Result", "Feedback"))
        self._register(
            {
                goal: self._parse(goal_text, goal, source),
                result: self._parse(result_text, result, source),
                feedback: self._parse(feedback_text, feedback, source),
            },
            source,
        )
        uuid = _nested("unique_identifier_msgs/msg/UUID")
        send_goal = self._add_service(
            f"{name}_SendGoal",
            ([], [("goal_id", uuid), ("goal", _nested(goal))]),
            ([], [("accepted", _base("bool")), ("stamp", _nested("builtin_interfaces/msg/Time"))]),
        )
        get_result = self._add_service(
            f"{name}_GetResult",
            ([], [("goal_id", uuid)]),
            ([], [("status", _base("int8")), ("result", _nested(result))]),
        )
        feedback_message = f"{name}_FeedbackMessage"
        self._register(
            {feedback_message: ([], [("goal_id", uuid), ("feedback", _nested(feedback))])}, source
        )
        self.actions[name] = ActionTypes(
            name,
            goal,
            result,
            feedback,
            send_goal,
            get_result,
            feedback_message,
            self.service("action_msgs/srv/CancelGoal"),
        )

    # ------------------------------------------------------------- lookups
    def _fields(self, type_name: str) -> Fielddefs:
        defs = self.ts.fielddefs.get(type_name)
        if defs is None:
            raise InterfaceError(
                f"type {type_name!r} is not in the {self.store_name} store nor in the "
                "definition files given"
            )
        return list(defs[1])

    def service(self, name: str) -> ServiceTypes:
        if name not in self.services:
            raise InterfaceError(f"service type {name!r}: no .srv file given for it")
        return self.services[name]

    def action(self, name: str) -> ActionTypes:
        if name not in self.actions:
            raise InterfaceError(f"action type {name!r}: no .action file given for it")
        return self.actions[name]

    # ---------------------------------------------------------------- hash
    def type_hash(self, type_name: str) -> str:
        """RIHS01 of a message or service type (REP-2011).

        >>> Interfaces("jazzy").type_hash("std_msgs/msg/String")
        'RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18'
        """
        from rosbags.interfaces import Nodetype

        seen: dict[str, _TypeDescription] = {}

        def field(name: str, desc: FieldDesc) -> _Field:
            increment, capacity, string_capacity, nested = 0, 0, 0, ""
            if desc[0] == Nodetype.ARRAY:
                increment, capacity = _ARRAY, desc[1][1]
                desc = desc[1][0]
            elif desc[0] == Nodetype.SEQUENCE:
                bound = desc[1][1]
                increment, capacity = (_BOUNDED_SEQUENCE, bound) if bound else (_SEQUENCE, 0)
                desc = desc[1][0]
            if desc[0] == Nodetype.NAME:
                nested = desc[1]
                struct(nested)
                type_id = increment + _NESTED
            else:
                base, bound = desc[1]
                if base == "string" and bound:
                    string_capacity = bound
                    base = "bounded_string"
                if base not in _TYPE_ID:
                    raise InterfaceError(f"field {name}: type {base!r} cannot be hashed")
                type_id = increment + _TYPE_ID[base]
            return {
                "name": name,
                "type": {
                    "type_id": type_id,
                    "capacity": capacity,
                    "string_capacity": string_capacity,
                    "nested_type_name": nested,
                },
            }

        def struct(name: str) -> _TypeDescription:
            if name not in seen:
                fields = self._fields(name) or [
                    ("structure_needs_at_least_one_member", _base("uint8"))
                ]
                seen[name] = {"type_name": name, "fields": []}
                seen[name]["fields"] = [field(n, d) for n, d in fields]
            return seen[name]

        top = struct(type_name)
        description = {
            "type_description": top,
            "referenced_type_descriptions": [v for k, v in sorted(seen.items()) if k != type_name],
        }
        return "RIHS01_" + hashlib.sha256(json.dumps(description).encode()).hexdigest()

    # ----------------------------------------------------------------- CDR
    def _build(self, type_name: str, value: JsonValue, where: str) -> object:
        import numpy as np
        from rosbags.interfaces import Nodetype

        if not isinstance(value, Mapping):
            raise InterfaceError(f"{where}: expected an object for {type_name}, got {value!r}")
        fields = self._fields(type_name)
        names = {n for n, _ in fields}
        extra = sorted(set(value) - names)
        if extra:
            raise InterfaceError(f"{where}.{extra[0]}: {type_name} has no such field")
        args: dict[str, object] = {}  # the message class's constructor arguments
        for name, desc in fields:
            here = f"{where}.{name}"
            given = value.get(name)
            if desc[0] == Nodetype.NAME:
                args[name] = self._build(desc[1], given or {}, here)
                continue
            if desc[0] == Nodetype.BASE:
                args[name] = self._scalar(desc[1][0], given, here)
                continue
            (inner, count) = desc[1]
            items = list(given) if given is not None else []
            if given is not None and isinstance(given, str | bytes | Mapping):
                raise InterfaceError(f"{here}: expected a list")
            if desc[0] == Nodetype.ARRAY and given is None:
                items = [None] * count
            if (desc[0] == Nodetype.ARRAY and len(items) != count) or (
                desc[0] == Nodetype.SEQUENCE and count and len(items) > count
            ):
                raise InterfaceError(f"{here}: {len(items)} items, expected {count}")
            if inner[0] == Nodetype.NAME:
                args[name] = [
                    self._build(inner[1], item or {}, f"{here}[{i}]")
                    for i, item in enumerate(items)
                ]
            elif inner[1][0] in _NUMPY:
                scalars = [
                    self._scalar(inner[1][0], x, f"{here}[{i}]") for i, x in enumerate(items)
                ]
                args[name] = np.array(scalars, dtype=_NUMPY[inner[1][0]])
            else:
                args[name] = [
                    self._scalar(inner[1][0], x, f"{here}[{i}]") for i, x in enumerate(items)
                ]
        return self.ts.types[type_name](**args)

    @staticmethod
    def _scalar(base: str, value: JsonValue, where: str) -> str | bool | int | float:
        if base == "string":
            if value is None:
                return ""
            if not isinstance(value, str):
                raise InterfaceError(f"{where}: expected a string, got {value!r}")
            return value
        if base == "bool":
            if value is None:
                return False
            if not isinstance(value, bool):
                raise InterfaceError(f"{where}: expected true or false, got {value!r}")
            return value
        if value is None:
            return 0.0 if base.startswith("float") else 0
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InterfaceError(f"{where}: expected a number, got {value!r}")
        if base.startswith("float"):
            return float(value)
        if not float(value).is_integer():
            raise InterfaceError(f"{where}: expected an integer, got {value!r}")
        return int(value)

    def encode(self, type_name: str, value: Mapping[str, JsonValue]) -> bytes:
        """CDR bytes (with the 4-byte header) of ``value`` as ``type_name``.

        Fields left out take ROS's defaults (0, "", false, empty).

        >>> Interfaces("jazzy").encode("std_msgs/msg/String", {"data": "hi"}).hex()
        '0001000003000000686900'
        """
        message = self._build(type_name, value, type_name)
        try:
            return bytes(self.ts.serialize_cdr(message, type_name))
        except (OverflowError, ValueError, TypeError) as err:
            raise InterfaceError(f"{type_name}: cannot serialise: {err}") from None

    def decode(self, type_name: str, data: bytes) -> MessageData:
        """The plain value (dicts, lists, numbers, strings) of CDR bytes."""
        try:
            message = self.ts.deserialize_cdr(bytes(data), type_name)
        except Exception as err:  # truncated or foreign bytes: any parser error
            raise InterfaceError(f"{type_name}: cannot deserialise: {err}") from None
        plain = _plain(message)
        assert isinstance(plain, dict)  # a message deserialises to a dataclass
        return plain


def _plain(value: object) -> JsonValue:
    """A deserialised rosbags value as plain data (dataclasses to dicts, arrays to lists)."""
    if hasattr(value, "__dataclass_fields__"):
        return {
            k: _plain(getattr(value, k))
            for k in value.__dataclass_fields__
            if not k.startswith("__")  # rosbags' __msgtype__
        }
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value

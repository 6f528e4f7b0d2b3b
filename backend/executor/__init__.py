"""The PN Executor (paper II.B, IV): a pure, deterministic interpreter of the
interpreted Petri net, typed run records with replay, the selection-policy
hook for learning, and an asyncio driver around an abstract action backend.
Semantics: docs/execution.md."""

from backend.executor.actions import (
    ActionBackend,
    ActionListener,
    InProcessBackend,
    InstantOutcome,
    RoutingBackend,
)
from backend.executor.driver import Driver
from backend.executor.exclusive_conditions import Conflict, find_conflicts
from backend.executor.interpreter import (
    Cancel,
    Dispatch,
    Effect,
    Instance,
    Interpreter,
    OperatorRefused,
    Resume,
    Suspend,
)
from backend.executor.locations import LocationMap, ServerAddress, load_locations, parse_locations
from backend.executor.policy import (
    Choice,
    FirstActionPolicy,
    HighestReliabilityPolicy,
    SelectionPolicy,
)
from backend.executor.records import (
    EventSink,
    FanOutSink,
    JsonLinesSink,
    ListSink,
    Record,
    Selection,
    record_from_dict,
    records_from_json_lines,
)
from backend.executor.replay import replay_marking, replay_markings
from backend.executor.tables import STATUSES, ExecTables, status_targets
from backend.petri.action_reports import ActionOutcome

__all__ = [
    "STATUSES",
    "ActionBackend",
    "ActionListener",
    "ActionOutcome",
    "Cancel",
    "Choice",
    "Conflict",
    "Dispatch",
    "Driver",
    "Effect",
    "EventSink",
    "ExecTables",
    "FanOutSink",
    "FirstActionPolicy",
    "HighestReliabilityPolicy",
    "InProcessBackend",
    "Instance",
    "InstantOutcome",
    "Interpreter",
    "JsonLinesSink",
    "ListSink",
    "LocationMap",
    "OperatorRefused",
    "Record",
    "Resume",
    "RoutingBackend",
    "Selection",
    "SelectionPolicy",
    "ServerAddress",
    "Suspend",
    "find_conflicts",
    "load_locations",
    "parse_locations",
    "record_from_dict",
    "records_from_json_lines",
    "replay_marking",
    "replay_markings",
    "status_targets",
]

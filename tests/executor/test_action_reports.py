"""The listeners of action reports take exactly the protocol's signatures.

The protocol (backend/petri/action_reports.py) is structural: the driver and
the interpreter implement it without naming it, and the task-server clients
call it positionally and by keyword. A parameter renamed, reordered or given
another default in one place only would break a caller at run time; here it
fails at once.
"""

from __future__ import annotations

import inspect
from dataclasses import fields

import pytest

from backend.executor.driver import Driver
from backend.executor.interpreter import Interpreter
from backend.executor.records import ActionFinished
from backend.petri.action_reports import ActionListener, ActionOutcome

REPORTS = ("action_started", "action_event", "action_finished")


@pytest.mark.parametrize("listener", [Driver, Interpreter], ids=lambda c: c.__name__)
@pytest.mark.parametrize("report", REPORTS)
def test_a_listener_takes_the_protocol_signature(listener: type, report: str) -> None:
    assert inspect.signature(getattr(listener, report)) == inspect.signature(
        getattr(ActionListener, report)
    )


def test_the_comparison_sees_a_renamed_parameter() -> None:
    def action_event(self, request_id: str, name: str) -> None: ...

    assert inspect.signature(action_event) != inspect.signature(ActionListener.action_event)


def test_an_outcome_is_what_the_finished_record_carries() -> None:
    # The interpreter writes an outcome's fields into the action_finished record
    # by name: each must be a record field with the same default.
    for f in fields(ActionOutcome):
        assert f.name in ActionFinished.model_fields
        if f.name != "status":
            assert ActionFinished.model_fields[f.name].default == f.default
